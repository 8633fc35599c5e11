add_executable(svbrdf-server main.cc)
target_link_libraries(svbrdf-server PRIVATE svbrdf_server_api svbrdf_server_http svbrdf_server_photo_check svbrdf_server_coverage
                                            svbrdf_server_service svbrdf_subprocess
                                            svbrdf_server_jobs svbrdf_server_blobs svbrdf_server_workers
                                            svbrdf_logging
                                            CLI11::CLI11)
target_compile_definitions(svbrdf-server PRIVATE SVBRDF_VERSION="${PROJECT_VERSION}")
