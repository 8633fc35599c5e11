svbrdf_library(NAME svbrdf_hash SOURCES sha256.cc)
svbrdf_test(NAME sha256_test SOURCES sha256_test.cc LIBS svbrdf_hash)
