# verge::localization suites.
verge_add_test(localization_pose_solver_test SOURCES pose_solver_test.cpp
  LINK verge::simulation verge::localization LABELS localization)
verge_add_test(localization_localizer_test SOURCES localizer_test.cpp
  LINK verge::simulation verge::localization LABELS localization)
verge_add_test(localization_coarse_test SOURCES coarse_test.cpp
  LINK verge::simulation verge::localization LABELS localization)
# The stages are internal: the suite reads their headers from localization/src.
verge_add_test(localization_stages_test SOURCES stages_test.cpp
  LINK verge::simulation verge::localization LABELS localization)
target_include_directories(localization_stages_test PRIVATE ${PROJECT_SOURCE_DIR}/localization/src)
# The robot file (and a scene read as one).
verge_add_test(localization_robot_config_test SOURCES robot_config_test.cpp
  LINK verge::simulation verge::localization LABELS localization)
# The as-built survey's pooling of the fixes' part offsets.
verge_add_test(localization_survey_test SOURCES survey_test.cpp
  LINK verge::localization LABELS localization)
# The choice of junctions to visit.
verge_add_test(localization_selection_test SOURCES selection_test.cpp
  LINK verge::localization LABELS localization)
