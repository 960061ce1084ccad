verge_unoptimised_when_instrumented()

# Shared test helpers (tests/support) and one folder of suites per module.
add_library(verge_test_support STATIC support/test_support.cpp)
target_include_directories(verge_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(verge_test_support PUBLIC verge::common GTest::gtest GTest::gmock)
target_compile_definitions(verge_test_support PUBLIC
  VERGE_DATASETS_DIR="${VERGE_DATASETS_DIR}"
  VERGE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VERGE_BINARY_DIR="${PROJECT_BINARY_DIR}")

foreach(_module common cad measurement localization simulation evaluation cli integration docs ros)
  # The CLI's tests and the docs' commands need the `verge` command.
  if(NOT VERGE_BUILD_CLI AND (_module STREQUAL "cli" OR _module STREQUAL "docs"))
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_module}/CMakeLists.txt)
    add_subdirectory(${_module})
  endif()
endforeach()

# The sanitized suite's skip list names real tests (scripts/sanitize.sh).
add_test(NAME sanitize_skip_list_names_tests
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_sanitize_skip.sh
          ${CMAKE_CURRENT_SOURCE_DIR}/sanitize_skip.txt ${PROJECT_BINARY_DIR})
set_tests_properties(sanitize_skip_list_names_tests PROPERTIES TIMEOUT 60 LABELS reliability)
