svbrdf_library(NAME svbrdf_server_workers SOURCES local_worker_pool.cc
               DEPS svbrdf_progress
               PRIVATE_DEPS svbrdf_subprocess svbrdf_logging absl::strings)
svbrdf_test(NAME local_worker_pool_test SOURCES local_worker_pool_test.cc
            LIBS svbrdf_server_workers)
