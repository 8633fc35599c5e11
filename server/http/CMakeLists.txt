# The HTTP/JSON layer (cpp-httplib, Debian's compiled library): tus uploads, SSE events, Range
# downloads, /metrics and /healthz over the same ServiceCore as gRPC.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)  # also for tests/
svbrdf_library(NAME svbrdf_server_http
               SOURCES http_status.cc http_server.cc job_routes.cc upload_routes.cc
                       event_routes.cc
               DEPS svbrdf_server_service
               PRIVATE_DEPS svbrdf_server_api svbrdf_proto PkgConfig::HTTPLIB svbrdf_hash
                            svbrdf_logging nlohmann_json::nlohmann_json)
target_compile_definitions(svbrdf_server_http PRIVATE SVBRDF_VERSION="${PROJECT_VERSION}")
svbrdf_test(NAME http_api_test SOURCES http_api_test.cc
            LIBS svbrdf_server_http svbrdf_hash PkgConfig::HTTPLIB nlohmann_json::nlohmann_json
            LABELS integration)
