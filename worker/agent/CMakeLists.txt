# The worker agent (`svbrdf-worker serve`): the only worker code that links gRPC.
# lease_options: what the agent decides on its own (options mapping, retryable faults, result
# files), no gRPC; agent: the WorkerService loop.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
svbrdf_library(NAME svbrdf_lease_options SOURCES lease_options.cc
               DEPS svbrdf_pipeline
               PRIVATE_DEPS svbrdf_names svbrdf_formats nlohmann_json::nlohmann_json absl::strings)
svbrdf_library(NAME svbrdf_agent SOURCES agent.cc
               DEPS svbrdf_lease_options svbrdf_pipeline svbrdf_progress
               PRIVATE_DEPS svbrdf_proto gRPC::grpc++ svbrdf_hash svbrdf_logging svbrdf_names
                            nlohmann_json::nlohmann_json absl::strings)
svbrdf_test(NAME lease_options_test SOURCES lease_options_test.cc LIBS svbrdf_lease_options)
svbrdf_test(NAME agent_test SOURCES agent_test.cc
            LIBS svbrdf_agent svbrdf_proto gRPC::grpc++ svbrdf_hash TIMEOUT 120)
