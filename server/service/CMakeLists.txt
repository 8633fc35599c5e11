svbrdf_library(NAME svbrdf_server_service
               SOURCES service_core.cc
               DEPS svbrdf_server_jobs svbrdf_server_blobs
               PRIVATE_DEPS svbrdf_hash svbrdf_logging svbrdf_names svbrdf_lease_options
                            nlohmann_json::nlohmann_json
                            absl::strings)
svbrdf_test(NAME service_core_test SOURCES service_core_test.cc
            LIBS svbrdf_server_service svbrdf_hash absl::str_format)
