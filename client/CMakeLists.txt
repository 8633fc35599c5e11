# Client library + the `svbrdf` CLI (gRPC code: links svbrdf_proto).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
svbrdf_library(NAME svbrdf_client
               SOURCES lib/client.cc
               DEPS svbrdf_proto svbrdf_status gRPC::grpc++
               PRIVATE_DEPS svbrdf_hash)
add_executable(svbrdf cli/main.cc)
target_link_libraries(svbrdf PRIVATE svbrdf_client CLI11::CLI11 nlohmann_json::nlohmann_json)
