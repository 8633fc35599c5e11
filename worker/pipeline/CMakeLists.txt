# svbrdf_pipeline: options (+ JSON config), the run report and the driver (ingest -> sfm -> mvs ->
# svbrdf -> export; geometry rounds of the svbrdf stage use the mvs stage's Poisson).
# The mvs stage (worker/mvs) is optional until it lands: SVBRDF_HAVE_MVS is defined when its
# target exists (worker/CMakeLists.txt adds mvs before pipeline).
set(SVBRDF_PIPELINE_DEPS svbrdf_ingest svbrdf_sfm svbrdf_svbrdf svbrdf_export svbrdf_progress svbrdf_status)
if(TARGET svbrdf_mvs)
  list(APPEND SVBRDF_PIPELINE_DEPS svbrdf_mvs)
endif()
svbrdf_library(NAME svbrdf_pipeline SOURCES options.cc report.cc pipeline.cc
               DEPS ${SVBRDF_PIPELINE_DEPS}
               PRIVATE_DEPS svbrdf_formats svbrdf_image svbrdf_mesh svbrdf_logging nlohmann_json::nlohmann_json
                            absl::strings)
if(TARGET svbrdf_mvs)
  target_compile_definitions(svbrdf_pipeline PUBLIC SVBRDF_HAVE_MVS=1)
endif()
svbrdf_test(NAME pipeline_test SOURCES pipeline_test.cc
            LIBS svbrdf_pipeline svbrdf_image svbrdf_mesh nlohmann_json::nlohmann_json)
