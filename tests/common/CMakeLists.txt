verge_add_test(common_tests
  SOURCES geometry_test.cpp camera_test.cpp json_test.cpp
  LINK verge::common)
