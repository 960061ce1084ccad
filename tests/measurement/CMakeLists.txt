# measurement suites: kinematics, vision (SUSAN, Hough, junction tracker), the verging loop,
# calibration and photogrammetry (against simulated heads), and the loop under injected faults.
verge_add_test(measurement_kinematics_tests
  SOURCES kinematics_test.cpp
  LINK verge::measurement)
verge_add_test(measurement_susan_tests
  SOURCES susan_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
verge_add_test(measurement_hough_tests
  SOURCES hough_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
verge_add_test(measurement_junction_tracker_tests
  SOURCES junction_tracker_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
verge_add_test(measurement_verging_tests
  SOURCES verging_test.cpp calibration_test.cpp photogrammetry_test.cpp parallel_shot_test.cpp
  LINK verge::simulation verge::measurement)
verge_add_test(measurement_verging_e2e_tests
  SOURCES verging_e2e_test.cpp
  LINK verge::simulation verge::measurement verge::cad)
verge_add_test(measurement_faults_tests
  SOURCES faults_test.cpp faults_rendered_test.cpp
  LINK verge::simulation verge::measurement verge::localization
  LABELS reliability)
