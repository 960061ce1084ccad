# Fault injection (issue 8): the decorators at the loop's level and a seeded Monte Carlo of
# the localiser under each fault (docs/reliability.md).
verge_add_test(measurement_faults_tests
  SOURCES faults_test.cpp faults_rendered_test.cpp
  LINK verge::measurement verge::localization
  LABELS reliability)
