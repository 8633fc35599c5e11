# svbrdf_pipeline: options (+ JSON config), the run report and the driver (ingest -> sfm -> mvs ->
# svbrdf -> export; geometry rounds of the svbrdf stage use the mvs stage's Poisson).
svbrdf_library(NAME svbrdf_pipeline SOURCES options.cc report.cc pipeline.cc
               DEPS svbrdf_ingest svbrdf_sfm svbrdf_mvs svbrdf_svbrdf svbrdf_export svbrdf_progress
                    svbrdf_status
               PRIVATE_DEPS svbrdf_formats svbrdf_image svbrdf_mesh svbrdf_logging nlohmann_json::nlohmann_json
                            absl::strings)
svbrdf_test(NAME pipeline_test SOURCES pipeline_test.cc
            LIBS svbrdf_pipeline svbrdf_image svbrdf_mesh nlohmann_json::nlohmann_json)
