# Fault injection decorators for the reliability tests (issue 8).
list(APPEND VERGE_MEASUREMENT_SOURCES src/fault_injection.cpp)
