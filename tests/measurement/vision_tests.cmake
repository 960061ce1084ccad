# Vision suites (issue 4): SUSAN, the normalised Hough transform, the junction tracker.
verge_add_test(measurement_susan_tests
  SOURCES susan_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
verge_add_test(measurement_hough_tests
  SOURCES hough_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
verge_add_test(measurement_junction_tracker_tests
  SOURCES junction_tracker_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc)
