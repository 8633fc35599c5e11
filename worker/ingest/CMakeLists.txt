# svbrdf_ingest: checks, orients and groups the uploaded photos; writes COLMAP's 8-bit copies.
svbrdf_library(NAME svbrdf_ingest SOURCES ingest.cc blur.cc
               DEPS svbrdf_image svbrdf_progress svbrdf_status absl::status absl::statusor
               PRIVATE_DEPS svbrdf_hash svbrdf_logging svbrdf_stats absl::strings absl::str_format)
svbrdf_test(NAME ingest_test SOURCES ingest_test.cc
            LIBS svbrdf_ingest svbrdf_image svbrdf_logging absl::str_format)
