# svbrdf-worker: `run` (the pipeline on a photo folder) and `serve` (the worker agent).
add_executable(svbrdf-worker worker_main.cc)
target_link_libraries(svbrdf-worker PRIVATE svbrdf_agent svbrdf_pipeline svbrdf_logging
                                            svbrdf_progress CLI11::CLI11 absl::str_format)
