# (CAD suites)
