# svbrdf_raytrace: closest-hit and occlusion queries on static triangle meshes (Embree 3 inside;
# Embree and TBB stay private, the public header only needs Eigen and absl).
svbrdf_library(
  NAME svbrdf_raytrace
  SOURCES raytrace.cc
  DEPS Eigen3::Eigen svbrdf_status
  PRIVATE_DEPS embree TBB::tbb svbrdf_logging)

# Links Embree itself for embree_ray.h, the Ray -> RTCRay conversion it checks.
svbrdf_test(NAME raytrace_test SOURCES raytrace_test.cc LIBS svbrdf_raytrace embree)

# Throughput comparison against Embree's own stream and packet APIs; not a ctest test.
# Run build/bin/raytrace_benchmark (about half a minute on 2 cores).
add_executable(raytrace_benchmark raytrace_benchmark.cc)
target_link_libraries(raytrace_benchmark PRIVATE svbrdf_raytrace embree TBB::tbb
                                                 benchmark::benchmark)
