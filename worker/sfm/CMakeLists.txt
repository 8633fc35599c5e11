# svbrdf_sfm: structure from motion with the colmap binary (feature_extractor, matcher, mapper).
svbrdf_library(NAME svbrdf_sfm SOURCES sfm.cc
               DEPS svbrdf_ingest svbrdf_formats svbrdf_progress svbrdf_status
               PRIVATE_DEPS svbrdf_subprocess svbrdf_logging absl::strings absl::str_format)
# Against a fake colmap script: ~1 s (one step waits for a 0.3 s timeout).
svbrdf_test(NAME sfm_test SOURCES sfm_test.cc LIBS svbrdf_sfm)
