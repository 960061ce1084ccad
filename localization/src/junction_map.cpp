#include "verge/localization/junction_map.hpp"

#include "verge/common/error.hpp"

namespace verge::localization {

JunctionMap::JunctionMap(std::vector<MapJunction> junctions) : junctions_(std::move(junctions)) {
  for (size_t i = 0; i < junctions_.size(); ++i) {
    VERGE_THROW_IF(!index_.emplace(junctions_[i].id, i).second,
                   "junction map: duplicate junction id " << junctions_[i].id);
    VERGE_THROW_IF(!AllFinite(junctions_[i].p_in_world),
                   "junction map: junction " << junctions_[i].id << " has a non-finite position");
  }
}

std::vector<int> JunctionMap::Within(const Vec3& p, double radius_m) const {
  std::vector<int> out;
  for (const MapJunction& j : junctions_)
    if ((j.p_in_world - p).norm() <= radius_m) out.push_back(j.id);
  return out;
}

const MapJunction* JunctionMap::Find(int id) const {
  const auto it = index_.find(id);
  return it == index_.end() ? nullptr : &junctions_[it->second];
}

}  // namespace verge::localization
