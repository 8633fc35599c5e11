# libFuzzer targets (clang): the readers and request parsers that take bytes from outside.
# Built only in the `fuzz` preset (SVBRDF_FUZZ=ON, build-fuzz/); the release build registers one
# ctest test per target (label fuzz) that builds that preset's `fuzzers` target once and runs the
# fuzzer on seeds made from the simulator (run_fuzzer.sh): a fixed seed and a fixed number of
# inputs, about 60 s each on 2 cores, so that a run finds the same thing every time.
set(SVBRDF_FUZZERS fuzz_ply fuzz_colmap fuzz_json fuzz_ingest fuzz_requests)
if(SVBRDF_FUZZ)
  set(_libs_fuzz_ply svbrdf_mesh)
  set(_libs_fuzz_colmap svbrdf_formats)
  set(_libs_fuzz_json svbrdf_formats svbrdf_synth)
  set(_libs_fuzz_ingest svbrdf_ingest svbrdf_progress)
  set(_libs_fuzz_requests svbrdf_server_api svbrdf_server_blobs svbrdf_names svbrdf_proto)
  foreach(_fuzzer ${SVBRDF_FUZZERS})
    add_executable(${_fuzzer} ${_fuzzer}.cc)
    target_link_libraries(${_fuzzer} PRIVATE ${_libs_${_fuzzer}})
    target_link_options(${_fuzzer} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_custom_target(fuzzers DEPENDS ${SVBRDF_FUZZERS})
else()
  # Inputs per target: ~60 s each at the speeds measured on this machine (3.2k, 6.2k, 2.2k, 110
  # and 41k inputs/s); the run stops at 180 s whatever the count.
  set(_runs_fuzz_ply 150000)
  set(_runs_fuzz_colmap 300000)
  set(_runs_fuzz_json 120000)
  set(_runs_fuzz_ingest 6000)
  set(_runs_fuzz_requests 2000000)
  foreach(_fuzzer ${SVBRDF_FUZZERS})
    add_test(NAME ${_fuzzer}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh ${_fuzzer} ${_runs_${_fuzzer}} 180
                     ${PROJECT_SOURCE_DIR} $<TARGET_FILE:svbrdf-synth>
                     ${CMAKE_BINARY_DIR}/test-work/fuzz)
    # One build of the fuzz preset serves all: the first test to get the lock builds it.
    set_tests_properties(${_fuzzer} PROPERTIES LABELS "fuzz" TIMEOUT 2400 RESOURCE_LOCK fuzz_cpu)
  endforeach()
endif()
