# Closed-loop verging, calibration and photogrammetry suites (issue 4).
verge_add_test(measurement_verging_tests
  SOURCES verging_test.cpp calibration_test.cpp photogrammetry_test.cpp
  LINK verge::measurement)
# End to end on rendered images of the bundled mockup (simulated head + junction tracker).
verge_add_test(measurement_verging_e2e_tests
  SOURCES verging_e2e_test.cpp
  LINK verge::measurement verge::cad)
