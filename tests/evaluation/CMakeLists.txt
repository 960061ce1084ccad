# verge::evaluation: the metrics and the walk Monte Carlo with its shards, the user's
# calibration recipe and the single-junction study.
verge_add_test(evaluation_walk_bench_tests
  SOURCES walk_bench_test.cpp
  LINK verge::evaluation)
verge_add_test(evaluation_junction_study_tests
  SOURCES junction_study_test.cpp user_calibration_test.cpp
  LINK verge::evaluation)
verge_add_test(evaluation_survey_score_tests
  SOURCES survey_score_test.cpp
  LINK verge::evaluation)
