# The thin gRPC layer (and convert.h, which the HTTP layer shares).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
svbrdf_library(NAME svbrdf_server_api
               SOURCES grpc_status.cc convert.cc grpc_services.cc grpc_server.cc reflection_v1.cc
                       keda_scaler.cc
               DEPS svbrdf_server_service gRPC::grpc++
               PRIVATE_DEPS svbrdf_proto gRPC::grpc++_reflection svbrdf_logging
                            svbrdf_server_coverage nlohmann_json::nlohmann_json)
target_compile_definitions(svbrdf_server_api PRIVATE SVBRDF_VERSION="${PROJECT_VERSION}")
svbrdf_test(NAME grpc_api_test SOURCES grpc_api_test.cc
            LIBS svbrdf_server_api svbrdf_proto svbrdf_hash)
