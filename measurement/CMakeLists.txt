# verge::measurement: head kinematics, HeadDriver, simulated head and renderer, vision
# (SUSAN, normalised Hough, junction tracker), closed-loop verging, photogrammetry,
# calibration. Each part lists its sources in its own file.
set(VERGE_MEASUREMENT_SOURCES src/kinematics.cpp src/head_driver.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/head_sources.cmake)     # simulated head, renderer, scene
include(${CMAKE_CURRENT_SOURCE_DIR}/vision_sources.cmake)   # SUSAN, Hough, junction tracker
include(${CMAKE_CURRENT_SOURCE_DIR}/verging_sources.cmake)  # loop, photogrammetry, calibration
include(${CMAKE_CURRENT_SOURCE_DIR}/faults_sources.cmake OPTIONAL)  # fault injection
verge_add_library(measurement
  SOURCES ${VERGE_MEASUREMENT_SOURCES}
  PUBLIC_LINK verge::cad verge::common
  PRIVATE_LINK Ceres::ceres opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs
               Threads::Threads)
