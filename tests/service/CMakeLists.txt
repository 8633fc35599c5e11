# Service tests with real processes on loopback (svbrdf-server, svbrdf CLI, a fake worker).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
svbrdf_test(NAME service_integration_test SOURCES service_integration_test.cc
            LIBS svbrdf_client svbrdf_proto svbrdf_hash LABELS integration TIMEOUT 300)
target_compile_definitions(service_integration_test PRIVATE
                           SVBRDF_SERVER_BIN="$<TARGET_FILE:svbrdf-server>"
                           SVBRDF_CLI_BIN="$<TARGET_FILE:svbrdf>")
add_dependencies(service_integration_test svbrdf-server svbrdf)
