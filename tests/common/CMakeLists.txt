verge_add_test(common_tests
  SOURCES geometry_test.cpp camera_test.cpp json_test.cpp navigation_test.cpp image_test.cpp
          parallel_test.cpp reproducibility_test.cpp units_test.cpp
  LINK verge::common)
# Configuration limits and the replay of the fuzzers' regression inputs.
verge_add_test(common_config_limits_tests
  SOURCES config_limits_test.cpp
  LINK verge::common
  LABELS reliability)
