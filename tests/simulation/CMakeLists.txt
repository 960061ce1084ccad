# simulation suites: scene files, the renderer against OpenCV's projection, the simulated head.
verge_add_test(simulation_renderer_tests
  SOURCES renderer_test.cpp
  LINK verge::simulation opencv_core opencv_imgproc opencv_calib3d)
verge_add_test(simulation_simulated_head_tests
  SOURCES simulated_head_test.cpp
  LINK verge::simulation opencv_core opencv_imgproc opencv_calib3d)
verge_add_test(simulation_scene_tests
  SOURCES scene_test.cpp
  LINK verge::simulation)
verge_add_test(simulation_as_built_tests
  SOURCES as_built_test.cpp
  LINK verge::simulation)
verge_add_test(simulation_geometric_measurer_tests
  SOURCES geometric_measurer_test.cpp
  LINK verge::simulation)
