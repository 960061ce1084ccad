# verge::localization: junction selection, Ceres pose solver and covariance, Localizer
# (the embeddable API), walks with odometry priors.
verge_add_library(localization
  SOURCES
    src/version.cpp
    src/pose_solver.cpp
    src/junction_map.cpp
    src/noise_model.cpp
    src/selection.cpp
    src/measurer.cpp
    src/method.cpp
    src/localizer.cpp
    src/model_junction_map.cpp
    src/sequence.cpp
    src/head_measurers.cpp
    src/coarse.cpp
    src/stage_context.cpp
    src/fine_stage.cpp
    src/coarse_stage.cpp
    src/robot_config.cpp
    src/disambiguation.cpp
    src/verdict.cpp
    src/survey.cpp
  PUBLIC_LINK verge::measurement verge::cad verge::common
  PRIVATE_LINK Ceres::ceres)
