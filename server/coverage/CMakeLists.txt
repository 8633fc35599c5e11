# Capture feedback while shooting: a quick incremental COLMAP run on an open job's photos,
# summarised (directions not covered, theta_h range) as a "coverage" event.
svbrdf_library(NAME svbrdf_server_coverage
               SOURCES coverage_summary.cc coverage_monitor.cc
               DEPS svbrdf_server_jobs svbrdf_server_blobs svbrdf_formats svbrdf_progress
               PRIVATE_DEPS svbrdf_server_service svbrdf_image svbrdf_subprocess svbrdf_logging
                            svbrdf_stats svbrdf_status nlohmann_json::nlohmann_json
                            absl::strings absl::str_format)
svbrdf_test(NAME coverage_test SOURCES coverage_test.cc
            LIBS svbrdf_server_coverage svbrdf_formats svbrdf_stats)
# rodin-a's reference cameras when ../shared/data is there (SVBRDF_TEST_DATA elsewhere).
target_compile_definitions(coverage_test PRIVATE
                           SVBRDF_DEFAULT_TEST_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
