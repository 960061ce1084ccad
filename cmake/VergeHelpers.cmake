# Helpers shared by every module: one to add a library, one to add a test, one to add a
# benchmark (after COLMAP's CMakeHelper.cmake and Ceres' ceres_test()).

set(VERGE_WARNINGS -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor
                   -Wno-unused-parameter)
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  # GCC's -Wshadow=local has no clang spelling (the fuzz build uses clang).
  list(REMOVE_ITEM VERGE_WARNINGS -Wshadow=local)
endif()

set(VERGE_SANITIZER_TIMEOUT_FACTOR 3 CACHE STRING
    "Factor on every test's TIMEOUT when VERGE_SANITIZE or VERGE_FUZZ is on")

if(VERGE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# VERGE_FUZZ (clang only, docs/reliability.md): every verge target gets libFuzzer's coverage
# instrumentation plus ASan and UBSan; only the harnesses (verge_add_fuzzer) link libFuzzer's
# main. Libraries from the system (assimp, OpenCV, ...) are not instrumented.
if(VERGE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "VERGE_FUZZ needs clang (configure with CC=clang CXX=clang++)")
  endif()
  # Debug info comes from the build type (scripts/fuzz.sh: RelWithDebInfo, -O2 -g by
  # default; -O1 -gline-tables-only in CI, which is enough for symbolised reports).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# verge_unoptimised_when_instrumented(): in a sanitized or fuzz build, the calling
# directory (the tests, the command-line tool) compiles at -O0. Their own code is not where
# the run time goes (that is the libraries, which keep the build type's -O1), and unoptimised
# the instrumented build of these directories takes about a quarter less compile time.
macro(verge_unoptimised_when_instrumented)
  if(VERGE_SANITIZE OR VERGE_FUZZ)
    add_compile_options(-O0)
  endif()
endmacro()

# verge_add_fuzzer(<name> SOURCES ... [LINK ...]): a libFuzzer harness in bin/fuzz/.
function(verge_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${VERGE_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_LINK})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

# verge_add_library(<name> SOURCES ... [PUBLIC_LINK ...] [PRIVATE_LINK ...])
# Makes target verge_<name>, alias verge::<name>, with public headers in
# ${CMAKE_CURRENT_SOURCE_DIR}/include.
function(verge_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LINK;PRIVATE_LINK" ${ARGN})
  add_library(verge_${name} STATIC ${ARG_SOURCES})
  add_library(verge::${name} ALIAS verge_${name})
  set_target_properties(verge_${name} PROPERTIES EXPORT_NAME ${name}
                                                 OUTPUT_NAME verge_${name})
  target_include_directories(verge_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:include>)
  target_compile_options(verge_${name} PRIVATE ${VERGE_WARNINGS})
  target_link_libraries(verge_${name} PUBLIC ${ARG_PUBLIC_LINK} PRIVATE ${ARG_PRIVATE_LINK})
  set_property(GLOBAL APPEND PROPERTY VERGE_LIBRARIES verge_${name})
endfunction()

# verge_add_test(<name> SOURCES ... [LINK ...] [LABELS ...] [TIMEOUT s])
# One GoogleTest executable per suite, registered with ctest through gtest_discover_tests.
function(verge_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LINK;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${VERGE_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_LINK} verge_test_support GTest::gtest_main GTest::gtest
                                        GTest::gmock)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                           ${CMAKE_BINARY_DIR}/tests)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  # Sanitizer builds (docs/reliability.md): the timeout is a hang guard, and ASan + UBSan
  # (+ libFuzzer's coverage in the clang build) run the Ceres/Eigen Jet code 25-50 times
  # slower than Release (PoseSolver.SharedVergenceOffsetKeepsPhotogrammetryNeesConsistent:
  # 5.8 s CPU in Release, 160-300 s under the clang sanitizers), so it is scaled.
  if(VERGE_SANITIZE OR VERGE_FUZZ)
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${VERGE_SANITIZER_TIMEOUT_FACTOR}")
  endif()
  include(GoogleTest)
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR}
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}"
    DISCOVERY_TIMEOUT 60)
endfunction()

# verge_add_benchmark(<name> SOURCES ... [LINK ...])
function(verge_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${VERGE_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_LINK} benchmark::benchmark)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                           ${CMAKE_BINARY_DIR}/benchmarks)
endfunction()
