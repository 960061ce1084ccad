# Tests of the CLI's helpers (the plot writer).
verge_add_test(cli_plot_tests
  SOURCES plot_test.cpp
  LINK verge_cli opencv_imgcodecs)
# verge bench as a user runs it: --paper, --shard and --merge.
verge_add_test(cli_bench_tests
  SOURCES bench_test.cpp
  LINK verge_cli)
# verge localize as a user runs it: anytime options, head time and its motion bound.
verge_add_test(cli_localize_tests
  SOURCES localize_test.cpp
  LINK verge_cli)
# verge calibrate as a user runs it: the OpenCV and ROS camera files it writes.
verge_add_test(cli_calibrate_tests
  SOURCES calibrate_test.cpp
  LINK verge_cli)
# The `verge` binary as a script sees it (exit codes, --help, --json, -q): the build's copy, or
# $VERGE_BIN (CI runs it again against the installed binary).
verge_add_test(cli_contract_tests
  SOURCES contract_test.cpp
  LINK verge::common nlohmann_json::nlohmann_json)
add_dependencies(cli_contract_tests verge)
