#include "verge/cad/mesh.hpp"

#include <fstream>

#include "verge/common/error.hpp"

namespace verge::cad {

Vec3 TriangleMesh::Normal(size_t t) const {
  const auto& f = triangles[t];
  const Vec3 n = (vertices[f[1]] - vertices[f[0]]).cross(vertices[f[2]] - vertices[f[0]]);
  const double len = n.norm();
  return len > 0 ? Vec3(n / len) : Vec3::Zero();
}

void TriangleMesh::BoundingBox(Vec3* min, Vec3* max) const {
  if (vertices.empty()) {
    *min = *max = Vec3::Zero();
    return;
  }
  *min = *max = vertices.front();
  for (const Vec3& v : vertices) {
    *min = min->cwiseMin(v);
    *max = max->cwiseMax(v);
  }
}

void TriangleMesh::Validate(const std::string& what) const {
  for (size_t i = 0; i < vertices.size(); ++i) {
    VERGE_THROW_IF(!AllFinite(vertices[i]), what << ": vertex " << i << " is not finite");
  }
  const int n = static_cast<int>(vertices.size());
  for (size_t t = 0; t < triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      VERGE_THROW_IF(
          triangles[t][k] < 0 || triangles[t][k] >= n,
          what << ": triangle " << t << " refers to vertex " << triangles[t][k] << " of " << n);
    }
  }
}

void Append(TriangleMesh* mesh, const TriangleMesh& other) {
  const int offset = static_cast<int>(mesh->vertices.size());
  mesh->vertices.insert(mesh->vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const auto& f : other.triangles) {
    mesh->triangles.push_back({f[0] + offset, f[1] + offset, f[2] + offset});
  }
}

TriangleMesh MakeBox(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                            i & 4 ? hi.z() : lo.z());
  }
  // Faces with outward normals (counter-clockwise seen from outside).
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({q[0], q[1], q[2]});
    m.triangles.push_back({q[0], q[2], q[3]});
  }
  return m;
}

void WriteObj(const std::string& path, const TriangleMesh& mesh, const std::string& header) {
  std::ofstream out(path);
  VERGE_THROW_IF(!out, path << ": cannot write OBJ file");
  if (!header.empty()) out << header;
  out.precision(9);
  for (const Vec3& v : mesh.vertices) out << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (const auto& f : mesh.triangles) {
    out << "f " << f[0] + 1 << " " << f[1] + 1 << " " << f[2] + 1 << "\n";
  }
  VERGE_THROW_IF(!out, path << ": write failed");
}

}  // namespace verge::cad
