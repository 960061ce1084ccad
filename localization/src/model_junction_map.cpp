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
