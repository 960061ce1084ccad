#include <algorithm>

#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/localization/junction_map.hpp"

namespace verge::localization {
namespace {

std::vector<MapJunction> JunctionsOf(const cad::Model& model) {
  std::vector<MapJunction> out;
  out.reserve(model.junctions().size());
  for (const cad::Junction& j : model.junctions()) {
    MapJunction m;
    m.id = j.id;
    m.p_in_world = j.position;
    m.branch_directions = j.branch_directions;
    // Each branch runs from the junction to the end of its line it points to.
    for (size_t b = 0; b < j.branch_directions.size(); ++b) {
      double length = 0.0;
      if (b < j.branch_line_ids.size()) {
        const int id = j.branch_line_ids[b];
        if (id >= 0 && id < static_cast<int>(model.lines().size()) && model.lines()[id].id == id) {
          const cad::FeatureLine& line = model.lines()[id];
          length = std::max((line.a - j.position).dot(j.branch_directions[b]),
                            (line.b - j.position).dot(j.branch_directions[b]));
        }
      }
      m.branch_lengths_m.push_back(std::max(0.0, length));
    }
    for (int part : j.parts) {
      if (part < 0 || part >= static_cast<int>(model.parts().size())) continue;
      m.parts.push_back(part);
      m.part_centroids.push_back(model.parts()[part].centroid);
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace

ModelJunctionMap::ModelJunctionMap(std::shared_ptr<const cad::Model> model)
    : JunctionMap(model ? JunctionsOf(*model) : std::vector<MapJunction>{}),
      model_(std::move(model)) {
  VERGE_THROW_IF(!model_, "ModelJunctionMap: null model");
}

std::vector<int> ModelJunctionMap::Within(const Vec3& p, double radius_m) const {
  return model_->JunctionsWithin(p, radius_m);
}

bool ModelJunctionMap::IsVisible(const Vec3& from, const Vec3& to) const {
  return model_->IsVisible(from, to);
}

}  // namespace verge::localization
