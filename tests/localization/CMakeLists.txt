# (localization suites)
