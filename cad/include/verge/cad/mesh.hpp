// A plain indexed triangle mesh in the world (CAD) frame, metres. No third-party type.
#pragma once

#include <array>
#include <vector>

#include "verge/common/geometry.hpp"

namespace verge::cad {

struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;  // indices into vertices, counter-clockwise

  size_t num_vertices() const { return vertices.size(); }
  size_t num_triangles() const { return triangles.size(); }
  bool empty() const { return triangles.empty(); }
  // Unit normal of triangle t (zero for a degenerate triangle).
  Vec3 Normal(size_t t) const;
  // Axis-aligned bounding box; (0,0,0)-(0,0,0) when empty.
  void BoundingBox(Vec3* min, Vec3* max) const;
  // Throws verge::Error (naming `what`) on out-of-range indices or non-finite coordinates.
  void Validate(const std::string& what) const;
};

// Appends `other` to `mesh` (for building models out of parts).
void Append(TriangleMesh* mesh, const TriangleMesh& other);
// An axis-aligned box as 12 triangles with outward normals.
TriangleMesh MakeBox(const Vec3& min, const Vec3& max);
// Writes a Wavefront OBJ (v / f lines, metres). Throws verge::Error on I/O failure.
void WriteObj(const std::string& path, const TriangleMesh& mesh, const std::string& header = "");

}  // namespace verge::cad
