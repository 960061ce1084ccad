# verge::localization: junction selection, Ceres pose solver and covariance, Localizer
# (the embeddable API), walks with odometry priors.
verge_add_library(localization
  SOURCES
    src/version.cpp
  PUBLIC_LINK verge::measurement verge::cad verge::common
  PRIVATE_LINK Ceres::ceres)
