# End-to-end checks of the `grcpose` executable: exit codes, error messages, no partial outputs.
if(TARGET grcpose)
  add_test(NAME Cli.EndToEndAndBadInput
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:grcpose>
                   ${CMAKE_CURRENT_BINARY_DIR}/cli_test_work)
  set_tests_properties(Cli.EndToEndAndBadInput PROPERTIES TIMEOUT 600)
endif()

# The installed package and the example built against it (install_test.sh).
if(TARGET grcpose)
  add_test(NAME Install.ExampleMatchesCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/install_test_work)
  set_tests_properties(Install.ExampleMatchesCli PROPERTIES TIMEOUT 900)
endif()
