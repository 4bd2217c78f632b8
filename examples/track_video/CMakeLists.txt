# A program built against the INSTALLED grcpose package (cmake --install), as a user would:
#   cmake -S examples/track_video -B build-example -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.25)
project(track_video LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(grcpose REQUIRED)
add_executable(track_video track_video.cc)
target_link_libraries(track_video PRIVATE grcpose::grcpose)
# The posterior adapter's libtorch module, when the package has one (GRCPOSE_TORCH_MODULE at run
# time tells a program outside the package's prefix where it is).
message(STATUS "grcpose torch module: ${grcpose_TORCH_MODULE}")
