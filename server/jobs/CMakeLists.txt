svbrdf_library(NAME svbrdf_server_jobs
               SOURCES job_store.cc memory_job_store.cc sqlite_job_store.cc
               DEPS svbrdf_status
               PRIVATE_DEPS SQLite::SQLite3 nlohmann_json::nlohmann_json)
svbrdf_test(NAME job_store_test SOURCES job_store_test.cc
            LIBS svbrdf_server_jobs nlohmann_json::nlohmann_json SQLite::SQLite3)
