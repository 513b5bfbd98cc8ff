# CLI end-to-end tests: run the real facadelab-cli binary.
add_test(NAME cli.help_lists_subcommands
  COMMAND ${CMAKE_COMMAND} -DCLI=$<TARGET_FILE:facadelab-cli>
          -P ${CMAKE_CURRENT_SOURCE_DIR}/help_test.cmake)
