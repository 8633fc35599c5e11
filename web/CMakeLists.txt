# The web front-end (TypeScript, three.js), bundled by esbuild into build/web-app/, which
# svbrdf-server serves at / (--web-dir; default ../web-app beside the binary). Needs node and the npm
# packages of web/package-lock.json (deploy/install-deps.sh runs npm ci); without them the app is
# not built and the server serves the API alone.
find_program(SVBRDF_NODE node)
if(SVBRDF_NODE AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/esbuild)
  file(GLOB_RECURSE _web_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.ts
       ${CMAKE_CURRENT_SOURCE_DIR}/static/*)
  add_custom_command(
    OUTPUT ${CMAKE_BINARY_DIR}/web-app/app.js ${CMAKE_BINARY_DIR}/web-app/index.html
    COMMAND ${SVBRDF_NODE} build.mjs --out ${CMAKE_BINARY_DIR}/web-app
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    DEPENDS ${_web_sources} build.mjs package-lock.json
    COMMENT "Bundling the web app into ${CMAKE_BINARY_DIR}/web-app")
  add_custom_target(svbrdf_web ALL DEPENDS ${CMAKE_BINARY_DIR}/web-app/app.js)
  # The TypeScript compiler's strict check of the app (esbuild only strips the types).
  add_test(NAME web_typecheck
           COMMAND ${SVBRDF_NODE} node_modules/typescript/bin/tsc --noEmit -p .
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(web_typecheck PROPERTIES LABELS "unit;web" TIMEOUT 300)
  # The viewer's up from the photos against walk-arounds with a known up (sideways portraits too).
  add_test(NAME web_photos_up COMMAND ${SVBRDF_NODE} tests/photos_up_test.mjs
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(web_photos_up PROPERTIES LABELS "unit;web" TIMEOUT 120)
  # The app in headless Chromium against a real server and worker: sign in, upload `small`,
  # SUCCEEDED, the viewer and the glb in <model-viewer> (tests/app_test.mjs).
  add_test(NAME web_app
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/app_test.sh $<TARGET_FILE:svbrdf-server>
                   $<TARGET_FILE:svbrdf-synth> ${CMAKE_BINARY_DIR}/web-app
                   ${CMAKE_BINARY_DIR}/test-work/web_app)
  set_tests_properties(web_app PROPERTIES LABELS "integration;web;slow" TIMEOUT 1800)
  # The viewer alone in headless Chromium on svbrdf_small_given's result (tests/viewer_test.mjs:
  # the GLSL BRDF against brdf.cc's, albedo and radiance against the files, light and views).
  add_test(NAME web_viewer
           COMMAND ${SVBRDF_NODE} tests/viewer_test.mjs
                   ${CMAKE_BINARY_DIR}/test-work/svbrdf_small_given/out/result
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(web_viewer PROPERTIES LABELS "integration;web" TIMEOUT 600
                                             FIXTURES_REQUIRED svbrdf_small_result)
else()
  message(STATUS "web/node_modules is missing (deploy/install-deps.sh): the web app is not built")
endif()

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
