cmake_minimum_required(VERSION 3.25)
project(grcpose VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# compile_commands.json for clang-tidy (tests/lint).
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GRCPOSE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GRCPOSE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GRCPOSE_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(GRCPOSE_BUILD_PYTHON "Build the Python module (pybind11) when pybind11 is installed" ON)
# The static libraries also go into the Python module (a shared object).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
option(GRCPOSE_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang; ASan + UBSan)" OFF)

# Before any add_subdirectory: tests are registered by tests/, fuzz/ and python/.
if(GRCPOSE_BUILD_TESTS)
  enable_testing()
endif()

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
# libtorch (Debian's libtorch-dev, CPU) for the posterior adapter in nn/; without it nn/ builds
# its stub and `grcpose track --adapt` fails with a clear message (exit 2).
find_package(Torch QUIET)
option(GRCPOSE_WITH_TORCH "Build the posterior adapter (nn/) on libtorch" ${Torch_FOUND})
if(GRCPOSE_WITH_TORCH AND NOT Torch_FOUND)
  message(FATAL_ERROR "GRCPOSE_WITH_TORCH=ON but find_package(Torch) failed (install libtorch-dev)")
endif()
message(STATUS "grcpose: posterior adapter on libtorch: ${GRCPOSE_WITH_TORCH}")

# Each module is one library; dependencies point only downward (docs/ARCHITECTURE.md).
function(grcpose_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(grcpose_${name} STATIC ${ARG_SOURCES})
  target_include_directories(grcpose_${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
                                                    $<INSTALL_INTERFACE:include>)
  target_link_libraries(grcpose_${name} PUBLIC ${ARG_DEPS})
  set_property(GLOBAL APPEND PROPERTY GRCPOSE_MODULES grcpose_${name})
endfunction()

add_subdirectory(src/grcpose)
add_subdirectory(src/grcpose/app)

# The library users link: every module, with the umbrella header include/grcpose/grcpose.h.
get_property(GRCPOSE_MODULES GLOBAL PROPERTY GRCPOSE_MODULES)
add_library(grcpose_library INTERFACE)
set_target_properties(grcpose_library PROPERTIES EXPORT_NAME grcpose)
target_include_directories(grcpose_library INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                     $<INSTALL_INTERFACE:include>)
target_link_libraries(grcpose_library INTERFACE ${GRCPOSE_MODULES})
add_library(grcpose::grcpose ALIAS grcpose_library)

# Installed package: headers, static libraries, the executable and grcposeConfig.cmake
# (find_package(grcpose) -> grcpose::grcpose).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS grcpose_library ${GRCPOSE_MODULES} EXPORT grcposeTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS grcpose RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY src/grcpose/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/grcpose
        FILES_MATCHING PATTERN "*.h" PATTERN "app" EXCLUDE)
install(FILES include/grcpose/grcpose.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/grcpose)
install(EXPORT grcposeTargets NAMESPACE grcpose:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/grcpose)
configure_package_config_file(cmake/grcposeConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/grcposeConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/grcpose)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/grcposeConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/grcposeConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/grcposeConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/grcpose)

if(GRCPOSE_BUILD_PYTHON)
  # Debian's interpreter (numpy, pytest and pybind11 are its packages), not one earlier in PATH.
  if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development)
  find_package(pybind11 CONFIG QUIET)
  if(Python3_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(STATUS "grcpose: pybind11 or Python 3 development files not found; no Python module")
  endif()
endif()

if(GRCPOSE_BUILD_TESTS)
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
