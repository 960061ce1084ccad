# Closed-loop verging, calibration and photogrammetry suites (issue 4).
verge_add_test(measurement_verging_tests
  SOURCES verging_test.cpp calibration_test.cpp photogrammetry_test.cpp
  LINK verge::measurement)
