# The HTTP API with real clients from outside: tus-js-client (npm, under node) against a real
# svbrdf-server (server/http/http_api_test covers the protocol in-process).
add_test(NAME http_tus_js_client
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tus_client_test.sh $<TARGET_FILE:svbrdf-server>
                 $<TARGET_FILE:svbrdf-synth> ${CMAKE_BINARY_DIR}/test-work/http_tus_js_client)
set_tests_properties(http_tus_js_client PROPERTIES LABELS "integration;web" TIMEOUT 300)
# The capture app's flow: uploads one at a time, verdicts by SSE, a retake, the job to SUCCEEDED.
add_test(NAME http_capture_app
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/capture_app_test.sh $<TARGET_FILE:svbrdf-server>
                 $<TARGET_FILE:svbrdf-synth> ${CMAKE_BINARY_DIR}/test-work/http_capture_app)
set_tests_properties(http_capture_app PROPERTIES LABELS "integration;web" TIMEOUT 900)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
