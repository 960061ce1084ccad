# verge::measurement: what a real head runs. Head kinematics K(q) and the HeadDriver
# interface; vision (SUSAN, normalised Hough, junction tracker, the CAD detector);
# closed-loop verging; the photogrammetry baseline; head, camera and mount calibration.
# No simulator: scenes, renderer and simulated heads are verge::simulation.
verge_add_library(measurement
  SOURCES
    src/kinematics.cpp
    src/head_driver.cpp
    src/susan.cpp
    src/hough.cpp
    src/junction_tracker.cpp
    src/cad_detector.cpp
    src/fixation_fit.cpp
    src/verging.cpp
    src/photogrammetry.cpp
    src/parallel_shot.cpp
    src/calibration.cpp
    src/mount_calibration.cpp
  PUBLIC_LINK verge::cad verge::common
  PRIVATE_LINK Ceres::ceres opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs
               Threads::Threads)
