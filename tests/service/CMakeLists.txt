# Service tests with real processes on loopback (svbrdf-server, svbrdf CLI, a fake worker).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
svbrdf_test(NAME service_integration_test SOURCES service_integration_test.cc
            LIBS svbrdf_client svbrdf_proto svbrdf_hash LABELS integration TIMEOUT 300)
target_compile_definitions(service_integration_test PRIVATE
                           SVBRDF_SERVER_BIN="$<TARGET_FILE:svbrdf-server>"
                           SVBRDF_CLI_BIN="$<TARGET_FILE:svbrdf>")
add_dependencies(service_integration_test svbrdf-server svbrdf)

# upload_benchmark: UploadPhoto throughput vs a raw gRPC stream of the same bytes, the HTTP tus
# upload vs UploadPhoto, and the heartbeat -> SSE event delay (not a test; run
# build/bin/upload_benchmark).
set(_bench_gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_bench_gen}/svbrdf/bench)
find_program(SVBRDF_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
set(_bench_out ${_bench_gen}/svbrdf/bench/bench_sink.pb.cc ${_bench_gen}/svbrdf/bench/bench_sink.pb.h
               ${_bench_gen}/svbrdf/bench/bench_sink.grpc.pb.cc
               ${_bench_gen}/svbrdf/bench/bench_sink.grpc.pb.h)
add_custom_command(
  OUTPUT ${_bench_out}
  COMMAND protobuf::protoc ARGS --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
          --cpp_out=${_bench_gen}/svbrdf/bench --grpc_out=${_bench_gen}/svbrdf/bench
          --plugin=protoc-gen-grpc=${SVBRDF_GRPC_CPP_PLUGIN} bench_sink.proto
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_sink.proto
  COMMENT "protoc bench_sink.proto"
  VERBATIM)
add_executable(upload_benchmark upload_benchmark.cc ${_bench_out})
set_source_files_properties(${_bench_out} PROPERTIES COMPILE_OPTIONS "-w")
target_include_directories(upload_benchmark SYSTEM PRIVATE ${_bench_gen})
target_link_libraries(upload_benchmark PRIVATE svbrdf_server_api svbrdf_server_http svbrdf_server_jobs
                                               svbrdf_server_blobs svbrdf_proto svbrdf_hash
                                               PkgConfig::HTTPLIB)

# load_benchmark: watchers, uploaders and unary probes against one real svbrdf-server
# (load_test.sh starts it). As a test (service_load_test) it asserts no failed call and every
# watcher's events in order to the end; the latencies it prints are figures, not limits.
add_executable(load_benchmark load_benchmark.cc)
target_link_libraries(load_benchmark PRIVATE svbrdf_proto svbrdf_hash)
add_test(NAME service_load_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/load_test.sh $<TARGET_FILE:svbrdf-server>
                 $<TARGET_FILE:load_benchmark> ${CMAKE_BINARY_DIR}/test-work/service_load
                 --watchers 200 --uploaders 50 --seconds 10)
set_tests_properties(service_load_test PROPERTIES LABELS "integration" TIMEOUT 300)

# The Python tests run Debian's /usr/bin/python3 with python3-grpcio (skipped, exit 77, without
# it) against svbrdf-server, with stubs generated from proto/ (svbrdf_py.py).
function(svbrdf_python_test NAME SCRIPT TIMEOUT)
  add_test(NAME ${NAME}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${SCRIPT}
                   $<TARGET_FILE:svbrdf-server> ${PROJECT_SOURCE_DIR}/proto ${ARGN})
  set_tests_properties(${NAME} PROPERTIES LABELS "integration" TIMEOUT ${TIMEOUT}
                                          SKIP_RETURN_CODE 77
                                          ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
endfunction()
# Interop: a client built only from the .proto files runs a job with a fake worker.
svbrdf_python_test(python_client_test python_client_test.py 120)
# KEDA's external scaler (proto/keda): the queue's length as the operator asks for it, to zero.
svbrdf_python_test(keda_scaler_test keda_scaler_test.py 120)
set_tests_properties(keda_scaler_test PROPERTIES LABELS "integration;deploy")
# Faults: 50 SIGKILLs of the server (seed 1) during uploads, commits and completions; after each
# restart the database is intact and nothing acknowledged is lost or duplicated, and the last
# start's garbage collection leaves nothing behind (crash_test.py says what it checks).
svbrdf_python_test(service_crash_test crash_test.py 600 50 1)
# Faults: the data directory on a 24 MiB tmpfs that fills up (RESOURCE_EXHAUSTED, nothing lost,
# resume once space returns). Needs root for the mount; skipped (77) otherwise.
svbrdf_python_test(service_disk_full_test disk_full_test.py 120)

# End to end with the real worker agent, pipeline and COLMAP (worker_e2e.sh says what each
# asserts). Seconds measured on 2 shared cores.
set(_e2e ${CMAKE_CURRENT_SOURCE_DIR}/worker_e2e.sh)
foreach(_mode submit kill9 server_kill9 cancel drain)
  add_test(NAME service_worker_e2e_${_mode}
           COMMAND ${_e2e} ${_mode} $<TARGET_FILE:svbrdf-server> $<TARGET_FILE:svbrdf>
                   $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-eval>
                   ${CMAKE_BINARY_DIR}/test-work/service_worker_e2e_${_mode})
endforeach()
set_tests_properties(service_worker_e2e_submit PROPERTIES LABELS "integration;slow" TIMEOUT 1800)
set_tests_properties(service_worker_e2e_kill9 service_worker_e2e_server_kill9
                     PROPERTIES LABELS "integration;slow" TIMEOUT 1200)
set_tests_properties(service_worker_e2e_cancel PROPERTIES LABELS "integration" TIMEOUT 600)
set_tests_properties(service_worker_e2e_drain PROPERTIES LABELS "integration" TIMEOUT 600)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
