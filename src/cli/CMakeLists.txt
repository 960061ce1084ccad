# The `verge` command: a thin main that dispatches to RunX functions kept in the
# verge_cli library, so that tests can call them.
verge_unoptimised_when_instrumented()
add_library(verge_cli STATIC
  cli_util.cpp
  inspect_command.cpp
  mockup_command.cpp
  view_command.cpp
  simulate_command.cpp
  junctions_command.cpp
  measure_command.cpp
  localize_command.cpp
  bench_command.cpp
  bench_report.cpp
  bench_paper.cpp
  bench_plots.cpp
  calibrate_command.cpp
  plot.cpp
  top_view.cpp
  survey_report.cpp)
target_include_directories(verge_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(verge_cli PRIVATE ${VERGE_WARNINGS})
target_compile_definitions(verge_cli PUBLIC VERGE_DATASETS_DIR="${VERGE_DATASETS_DIR}")
target_link_libraries(verge_cli PUBLIC verge::evaluation verge::simulation verge::localization verge::measurement verge::cad
  verge::common CLI11::CLI11 opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads)

add_executable(verge main.cpp)
target_compile_options(verge PRIVATE ${VERGE_WARNINGS})
target_link_libraries(verge PRIVATE verge_cli)
