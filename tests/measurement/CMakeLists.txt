verge_add_test(measurement_kinematics_tests
  SOURCES kinematics_test.cpp
  LINK verge::measurement)
