# Closed-loop verging, photogrammetry baseline, head and camera calibration (issue 4).
list(APPEND VERGE_MEASUREMENT_SOURCES src/verging.cpp src/calibration.cpp src/photogrammetry.cpp
     src/cad_detector.cpp src/geometric_head.cpp src/simulation_rig.cpp
     src/mount_calibration.cpp)
