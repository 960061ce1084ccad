# verge::simulation: the simulated world behind the HeadDriver interface. Scene files,
# the renderer, the simulated (rendering) and geometric heads, the calibration rig
# (checkerboards and the three-crosses plate on rendered or synthetic views), fault
# injection, and the geometric measurer (fixations drawn from the noise model). Used by
# verge::evaluation, the tests and the CLI; verge::measurement and verge::localization
# never link it, so a robot binary carries no renderer.
verge_add_library(simulation
  SOURCES
    src/scene.cpp
    src/as_built_spec.cpp
    src/as_built.cpp
    src/renderer.cpp
    src/simulated_head.cpp
    src/geometric_head.cpp
    src/simulation_rig.cpp
    src/fault_injection.cpp
    src/geometric_measurer.cpp
  PUBLIC_LINK verge::localization verge::measurement verge::cad verge::common
  PRIVATE_LINK opencv_core opencv_imgproc opencv_calib3d Threads::Threads)
