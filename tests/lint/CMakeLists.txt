# Lint.FunctionSize: no function in src/grcpose longer than 120 lines (clang-tidy-16's
# readability-function-size over the files of compile_commands.json, two at a time).
find_program(GRCPOSE_CLANG_TIDY NAMES clang-tidy-16)
if(GRCPOSE_CLANG_TIDY AND CMAKE_EXPORT_COMPILE_COMMANDS)
  add_test(NAME Lint.FunctionSize
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/function_size.sh ${GRCPOSE_CLANG_TIDY}
                   ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR} 2)
  set_tests_properties(Lint.FunctionSize PROPERTIES TIMEOUT 900 PROCESSORS 2)
else()
  message(STATUS "grcpose: clang-tidy-16 not found; Lint.FunctionSize is not registered")
endif()
