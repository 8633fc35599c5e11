# svbrdf_pipeline: options (+ JSON config), the run report and the driver (ingest -> sfm -> mvs ->
# svbrdf -> export; geometry rounds of the svbrdf stage use the mvs stage's Poisson).
svbrdf_library(NAME svbrdf_pipeline SOURCES options.cc report.cc pipeline.cc
               DEPS svbrdf_ingest svbrdf_sfm svbrdf_mvs svbrdf_svbrdf svbrdf_export svbrdf_progress
                    svbrdf_status
               PRIVATE_DEPS svbrdf_formats svbrdf_image svbrdf_mesh svbrdf_logging nlohmann_json::nlohmann_json
                            absl::strings)
# worker/agent/lease_options{,_test}.cc still guard their mvs presets and test with
# #ifdef SVBRDF_HAVE_MVS; the definition keeps them compiled in until those guards go.
target_compile_definitions(svbrdf_pipeline PUBLIC SVBRDF_HAVE_MVS=1)
svbrdf_test(NAME pipeline_test SOURCES pipeline_test.cc
            LIBS svbrdf_pipeline svbrdf_image svbrdf_mesh nlohmann_json::nlohmann_json)
