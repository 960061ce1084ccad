# CAD suites: import (real files from Debian's assimp-testmodels, the invalid ones in a
# child process), feature lines and junctions, visibility against brute force, per-view
# predictions, the mockup.
verge_add_test(cad_import_tests SOURCES import_test.cpp LINK verge::cad TIMEOUT 600)
verge_add_test(cad_features_tests SOURCES features_test.cpp LINK verge::cad)
verge_add_test(cad_visibility_tests SOURCES visibility_test.cpp LINK verge::cad)
verge_add_test(cad_view_tests SOURCES view_test.cpp LINK verge::cad)
verge_add_test(cad_mockup_tests SOURCES mockup_test.cpp LINK verge::cad)
