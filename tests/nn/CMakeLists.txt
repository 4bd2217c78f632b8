set(_nn_tests nn_testing.cc nn_plain_test.cc)
if(GRCPOSE_WITH_TORCH)
  list(APPEND _nn_tests adapter_test.cc)
endif()
grcpose_test(test_nn SOURCES ${_nn_tests} DEPS grcpose_nn)
target_include_directories(test_nn PRIVATE ${PROJECT_SOURCE_DIR}/tests)
# The same binary with no usable torch module: --adapt's error must name the file it tried.
add_test(NAME Adapter.WithoutTheTorchModule
  COMMAND test_nn --gtest_filter=Adapter.WithoutTheTorchModuleAdaptIsAClearOptionsError)
set_tests_properties(Adapter.WithoutTheTorchModule PROPERTIES
  ENVIRONMENT "GRCPOSE_TORCH_MODULE=${CMAKE_CURRENT_BINARY_DIR}/no-such-module.so")
