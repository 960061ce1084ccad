#include "verge/simulation/as_built.hpp"

#include <algorithm>
#include <sstream>
#include <string>
#include <unordered_map>

#include "verge/common/error.hpp"
#include "verge/common/random.hpp"

namespace verge::simulation {
namespace {

// p moved by a part's deviation: c + Exp(rotation) (p - c) + shift.
Vec3 Moved(const Vec3& p, const PartDeviation& d, const Vec3& centroid) {
  return centroid + ExpSO3(d.rotation_rad) * (p - centroid) + d.shift_m;
}

// The CAD junctions where the as-built world has them. Visibility is the CAD's as the
// world changes it, not the moved mesh's: parts displaced independently overlap or part
// at their contacts (a stiffener's corner sinks into its plate), which would hide or
// reveal junctions no real structure hides or reveals. A junction is seen from `from`
// when its CAD position is seen in the CAD model without its missing parts and with the
// extra boxes (`occluders`); a point that is no junction of this map is tested as it is.
class AsBuiltJunctionMap : public localization::JunctionMap {
 public:
  AsBuiltJunctionMap(std::vector<localization::MapJunction> junctions,
                     std::vector<Vec3> cad_positions, std::shared_ptr<const cad::Model> occluders)
      : JunctionMap(std::move(junctions)), occluders_(std::move(occluders)) {
    for (size_t k = 0; k < this->junctions().size(); ++k)
      cad_position_.emplace(Key(this->junctions()[k].p_in_world), cad_positions[k]);
  }
  bool IsVisible(const Vec3& from, const Vec3& to) const override {
    const auto it = cad_position_.find(Key(to));
    return occluders_->IsVisible(from, it != cad_position_.end() ? it->second : to);
  }

 private:
  static std::string Key(const Vec3& p) {
    return std::string(reinterpret_cast<const char*>(p.data()), 3 * sizeof(double));
  }
  std::shared_ptr<const cad::Model> occluders_;
  std::unordered_map<std::string, Vec3> cad_position_;
};

}  // namespace

bool AsBuiltPosition(const cad::Model& model, const std::vector<PartDeviation>& deviations,
                     int junction_id, Vec3* p_in_world) {
  if (junction_id < 0 || junction_id >= static_cast<int>(model.junctions().size())) return false;
  const cad::Junction& j = model.junctions()[junction_id];
  if (j.parts.empty()) {
    *p_in_world = j.position;  // on no part (cannot happen for a mesh's junction): as designed
    return true;
  }
  Vec3 sum = Vec3::Zero();
  int present = 0;
  for (int part : j.parts) {
    if (part < 0 || part >= static_cast<int>(deviations.size())) continue;
    if (deviations[part].missing) continue;
    sum += Moved(j.position, deviations[part], model.parts()[part].centroid);
    ++present;
  }
  if (present == 0) return false;
  *p_in_world = sum / present;
  return true;
}

bool AsBuiltWorld::TruePosition(int junction_id, Vec3* p_in_world) const {
  const localization::MapJunction* j = map ? map->Find(junction_id) : nullptr;
  if (j == nullptr) return false;
  *p_in_world = j->p_in_world;
  return true;
}

AsBuiltWorld MakeAsBuiltWorld(const cad::Model& model, const AsBuiltSpec& spec) {
  spec.Validate("as_built");
  const std::vector<cad::ModelPart>& parts = model.parts();
  AsBuiltWorld world;
  // Six draws per part whatever is listed, so that listing one part leaves the others'.
  Rng rng(spec.seed);
  world.deviations.resize(parts.size());
  for (size_t k = 0; k < parts.size(); ++k) {
    PartDeviation& d = world.deviations[k];
    d.part = static_cast<int>(k);
    for (int i = 0; i < 3; ++i) d.shift_m[i] = spec.part_shift_sigma_m * StandardNormal(rng);
    for (int i = 0; i < 3; ++i)
      d.rotation_rad[i] = spec.part_rotation_sigma_rad * StandardNormal(rng);
  }
  for (const PartDeviation& listed : spec.parts) {
    VERGE_THROW_IF(listed.part < 0 || listed.part >= static_cast<int>(parts.size()),
                   "as_built: part " << listed.part << " does not exist (the model "
                                     << model.source() << " has " << parts.size()
                                     << " parts, ids 0.." << parts.size() - 1 << ")");
    world.deviations[listed.part] = listed;
  }

  // What stands: the CAD without its missing parts, with the extra boxes (their vertices
  // after the CAD's). The world's mesh is that with every CAD vertex moved with its part (a
  // part is a connected piece, so a vertex has one part); unmoved, it decides visibility.
  const cad::TriangleMesh& cad_mesh = model.mesh();
  const std::vector<int>& triangle_parts = model.triangle_parts();
  cad::TriangleMesh standing;
  standing.vertices = cad_mesh.vertices;
  for (size_t t = 0; t < cad_mesh.triangles.size(); ++t) {
    if (!world.deviations[triangle_parts[t]].missing)
      standing.triangles.push_back(cad_mesh.triangles[t]);
  }
  for (const ExtraBox& box : spec.extra) cad::Append(&standing, cad::MakeBox(box.min_m, box.max_m));
  VERGE_THROW_IF(standing.empty(), "as_built: every part of " << model.source() << " is missing");
  auto mesh = std::make_shared<cad::TriangleMesh>(standing);
  std::vector<int> vertex_part(cad_mesh.vertices.size(), -1);
  for (size_t t = 0; t < cad_mesh.triangles.size(); ++t)
    for (int v : cad_mesh.triangles[t]) vertex_part[v] = triangle_parts[t];
  for (size_t v = 0; v < cad_mesh.vertices.size(); ++v) {
    const int part = vertex_part[v];
    if (part >= 0) {
      mesh->vertices[v] = Moved(cad_mesh.vertices[v], world.deviations[part], parts[part].centroid);
    }
  }
  world.mesh = mesh;

  // The junctions where they are; visibility from what stands, unmoved.
  std::vector<localization::MapJunction> junctions;
  std::vector<Vec3> cad_positions;
  for (const cad::Junction& j : model.junctions()) {
    Vec3 p;
    if (!AsBuiltPosition(model, world.deviations, j.id, &p)) continue;
    localization::MapJunction m;
    m.id = j.id;
    m.p_in_world = p;
    m.branch_directions = j.branch_directions;
    m.parts = j.parts;
    junctions.push_back(std::move(m));
    cad_positions.push_back(j.position);
  }
  cad::ModelOptions world_options;
  world_options.merge_tolerance_m = model.tolerance_m();
  auto occluder_model = std::make_shared<const cad::Model>(
      cad::Model::FromMesh(std::move(standing), world_options, model.source() + " (as built)"));
  world.map = std::make_shared<AsBuiltJunctionMap>(std::move(junctions), std::move(cad_positions),
                                                   occluder_model);
  return world;
}

}  // namespace verge::simulation
