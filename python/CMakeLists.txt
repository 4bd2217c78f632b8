# The Python module `grcpose` (pybind11): importable from the build tree as build/python/grcpose*.so
# (PYTHONPATH=build/python). Tests: python/tests (pytest), registered with CTest.
pybind11_add_module(grcpose_python grcpose_python.cc)
set_target_properties(grcpose_python PROPERTIES OUTPUT_NAME grcpose
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(grcpose_python PRIVATE grcpose::grcpose)

if(GRCPOSE_BUILD_TESTS)
  add_test(NAME Python.Pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(Python.Pytest PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;GRCPOSE_BIN=$<TARGET_FILE:grcpose>;GRCPOSE_SOURCE_DIR=${PROJECT_SOURCE_DIR};GRCPOSE_BUILD_DIR=${CMAKE_BINARY_DIR};GRCPOSE_PYTHON_WORK=${CMAKE_CURRENT_BINARY_DIR}/pytest_work")
endif()
