svbrdf_library(NAME svbrdf_server_blobs
               SOURCES blob_store.cc disk_blob_store.cc memory_blob_store.cc
               DEPS svbrdf_status
               PRIVATE_DEPS svbrdf_hash)
svbrdf_test(NAME blob_store_test SOURCES blob_store_test.cc LIBS svbrdf_server_blobs svbrdf_hash)
