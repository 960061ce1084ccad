# Simulated head, renderer and scene files (issue 3).
verge_add_test(measurement_renderer_tests
  SOURCES renderer_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc opencv_calib3d)
verge_add_test(measurement_simulated_head_tests
  SOURCES simulated_head_test.cpp
  LINK verge::measurement opencv_core opencv_imgproc opencv_calib3d)
verge_add_test(measurement_scene_tests
  SOURCES scene_test.cpp
  LINK verge::measurement)
