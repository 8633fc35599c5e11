# svbrdf_proto: C++ messages and gRPC stubs of proto/svbrdf/v1/*.proto (and of grpc.reflection.v1,
# which Debian's gRPC does not serve, and of KEDA's external scaler interface). Only code that
# talks gRPC (server/api, worker/agent, client) links it: the generated headers cost seconds per
# file.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(SVBRDF_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(_proto_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_gen_dir})
set(_protos svbrdf/v1/reconstruction.proto svbrdf/v1/worker.proto grpc/reflection/v1/reflection.proto
            keda/externalscaler.proto)

set(_srcs)
foreach(_proto ${_protos})
  string(REGEX REPLACE "\\.proto$" "" _base ${_proto})
  set(_out ${_gen_dir}/${_base}.pb.cc ${_gen_dir}/${_base}.pb.h ${_gen_dir}/${_base}.grpc.pb.cc
           ${_gen_dir}/${_base}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${_out}
    COMMAND protobuf::protoc ARGS --proto_path=${_proto_dir} --cpp_out=${_gen_dir}
            --grpc_out=${_gen_dir} --plugin=protoc-gen-grpc=${SVBRDF_GRPC_CPP_PLUGIN} ${_proto}
    DEPENDS ${_proto_dir}/${_proto} ${_proto_dir}/svbrdf/v1/reconstruction.proto
    WORKING_DIRECTORY ${_proto_dir}
    COMMENT "protoc ${_proto}"
    VERBATIM)
  list(APPEND _srcs ${_out})
endforeach()

add_library(svbrdf_proto STATIC ${_srcs})
# Generated code is not ours to keep warning-free.
target_compile_options(svbrdf_proto PRIVATE -w)
target_include_directories(svbrdf_proto SYSTEM PUBLIC ${_gen_dir})
target_link_libraries(svbrdf_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
