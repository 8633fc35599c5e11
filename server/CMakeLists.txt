# The service side (docs/DESIGN.md, "The service"; server/README.md): stores (jobs, blobs) are
# pure C++ without gRPC; only api/ (gRPC) and http/ (HTTP/JSON) link svbrdf_proto.
find_package(SQLite3 REQUIRED)
add_subdirectory(jobs)
add_subdirectory(blobs)
add_subdirectory(service)
add_subdirectory(api)
add_subdirectory(http)
add_subdirectory(photo_check)
add_subdirectory(coverage)
add_subdirectory(workers)
add_subdirectory(main)
