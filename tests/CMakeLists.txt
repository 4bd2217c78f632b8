# Test data from ../shared (real assets); tests that need it fail naming the path when absent.
set(GRCPOSE_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Shared test assets")

add_subdirectory(testing)

# grcpose_test(<name> SOURCES ... DEPS ...): one GoogleTest executable registered with CTest.
function(grcpose_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE grcpose_testing ${ARG_DEPS} GTest::gmock GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "GRCPOSE_SHARED_DATA_DIR=${GRCPOSE_SHARED_DATA_DIR}")
endfunction()

foreach(module core geometry mesh render io solvers refine features track nn eval synth app)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
add_subdirectory(lint)
