cmake_minimum_required(VERSION 3.25)
project(grcpose VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GRCPOSE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GRCPOSE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GRCPOSE_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(GRCPOSE_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang; ASan + UBSan)" OFF)

add_compile_options(-Wall -Wextra)
if(GRCPOSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(GRCPOSE_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GRCPOSE_BUILD_FUZZ needs clang (libFuzzer), e.g. CC=clang-16 CXX=clang++-16; "
                        "got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # Libraries get coverage instrumentation without libFuzzer's main; fuzz/CMakeLists.txt links
  # the targets with -fsanitize=fuzzer,address,undefined. Any UB report aborts (a finding).
  # FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION (the libFuzzer convention) lets parsers skip
  # checksums that random mutations cannot satisfy (png_gray16.cc: chunk CRCs).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -gline-tables-only)
  add_compile_definitions(FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d video)
find_package(nlohmann_json 3 REQUIRED)
find_package(assimp REQUIRED)
find_package(Ceres REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(libdeflate REQUIRED IMPORTED_TARGET libdeflate)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)
find_path(QHULL_INCLUDE_DIR libqhull_r/libqhull_r.h REQUIRED)
find_library(QHULL_R_LIBRARY qhull_r REQUIRED)

# Each module is one library; dependencies point only downward (docs/ARCHITECTURE.md).
function(grcpose_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(grcpose_${name} STATIC ${ARG_SOURCES})
  target_include_directories(grcpose_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(grcpose_${name} PUBLIC ${ARG_DEPS})
endfunction()

add_subdirectory(src/grcpose)
add_subdirectory(src/grcpose/app)

if(GRCPOSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(GRCPOSE_BUILD_FUZZ OR GRCPOSE_BUILD_TESTS)
  add_subdirectory(fuzz)
endif()
if(GRCPOSE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
