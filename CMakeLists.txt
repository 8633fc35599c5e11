cmake_minimum_required(VERSION 3.25)
project(svbrdf VERSION 0.1.0 LANGUAGES C CXX)

# Flash-photo SVBRDF reconstruction service (Nam et al. 2018). See README.md, docs/DESIGN.md and
# docs/FORMATS.md for the contracts between the parts below.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(SVBRDF_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
add_compile_options(-Wall -Wextra)
# Binaries that use no OpenImageIO symbol should not load it (~0.35 s per process start).
add_link_options(-Wl,--as-needed)
# Test time limits are multiplied by this: the svbrdf fits run about 12 times slower under the
# sanitizers (svbrdf_stage_test: 20 s in release, 238 s with ASan and UBSan on 2 cores).
set(SVBRDF_TEST_TIMEOUT_SCALE 1)
if(SVBRDF_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  set(SVBRDF_TEST_TIMEOUT_SCALE 10)
endif()
# libFuzzer targets (tests/fuzz; clang): everything instrumented for coverage, ASan and UBSan.
option(SVBRDF_FUZZ "Build the libFuzzer targets (with clang)" OFF)
if(SVBRDF_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenImageIO REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

# Debian's OpenImageIO target lists /usr/include/opencv4, which libopenimageio-dev does not
# install; CMake then refuses the target. Drop the missing directory (docs/DESIGN.md,
# "Dependencies").
get_target_property(_oiio_includes OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
if(_oiio_includes)
  list(FILTER _oiio_includes EXCLUDE REGEX "opencv4")
  set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
                                                            "${_oiio_includes}")
endif()

include(cmake/svbrdf_helpers.cmake)
enable_testing()

add_subdirectory(common)
add_subdirectory(worker)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(web)
add_subdirectory(tests)
