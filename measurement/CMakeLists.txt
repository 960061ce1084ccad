# verge::measurement: head kinematics, HeadDriver, simulated head and renderer, vision
# (SUSAN, normalised Hough, junction tracker), closed-loop verging, photogrammetry,
# calibration.
verge_add_library(measurement
  SOURCES
    src/kinematics.cpp
    src/head_driver.cpp
  PUBLIC_LINK verge::cad verge::common
  PRIVATE_LINK Ceres::ceres opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs)
