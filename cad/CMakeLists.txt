# verge::cad: assimp import (isolated) -> mesh -> feature lines -> junctions; visibility
# (CGAL AABB tree), per-view predictions, FLANN junction index; the mockup generator.
verge_add_library(cad
  SOURCES
    src/mesh.cpp
    src/mockup.cpp
    src/import.cpp
    src/model.cpp
  PUBLIC_LINK verge::common
  PRIVATE_LINK assimp::assimp CGAL::CGAL flann::flann_cpp)
