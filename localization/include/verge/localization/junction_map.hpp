// What the localiser needs to know about the CAD junctions: their world positions and
// branch directions, and whether one point sees another (occlusion). ModelJunctionMap
// answers from a cad::Model (AABB-tree ray casts); tests may use a FreeSpaceJunctionMap.
// Thread safety: immutable after construction; const methods may run concurrently when the
// underlying model allows it (cad::Model does).
#pragma once

#include <memory>
#include <unordered_map>
#include <vector>

#include "verge/common/geometry.hpp"

namespace verge::cad {
class Model;
}

namespace verge::localization {

struct MapJunction {
  int id = -1;
  Vec3 p_in_world = Vec3::Zero();       // metres, CAD frame
  std::vector<Vec3> branch_directions;  // unit directions of the lines leaving it (world)
  // Length (m) of each branch, from the junction to the end of its line; empty or a
  // missing entry means "long" (at least as long as any search window).
  std::vector<double> branch_lengths_m;
  // The CAD parts it belongs to (cad::Junction::parts) and their centroids (world, metres),
  // for the model-error term (ModelErrorTerms); empty when unknown.
  std::vector<int> parts;
  std::vector<Vec3> part_centroids;
};

class JunctionMap {
 public:
  explicit JunctionMap(std::vector<MapJunction> junctions);
  virtual ~JunctionMap() = default;
  const std::vector<MapJunction>& junctions() const { return junctions_; }
  // nullptr when no junction has this id.
  const MapJunction* Find(int id) const;
  // True when `to` is seen from `from` (nothing in between).
  virtual bool IsVisible(const Vec3& from, const Vec3& to) const = 0;
  // Ids of the junctions within radius_m of p (brute force here; indexed in subclasses).
  virtual std::vector<int> Within(const Vec3& p, double radius_m) const;

 private:
  std::vector<MapJunction> junctions_;
  std::unordered_map<int, size_t> index_;
};

// Junctions in free space: everything is visible (for synthetic tests and benchmarks).
class FreeSpaceJunctionMap : public JunctionMap {
 public:
  using JunctionMap::JunctionMap;
  bool IsVisible(const Vec3&, const Vec3&) const override { return true; }
};

// The junctions of a CAD model; visibility by the model's ray casts.
class ModelJunctionMap : public JunctionMap {
 public:
  explicit ModelJunctionMap(std::shared_ptr<const cad::Model> model);
  bool IsVisible(const Vec3& from, const Vec3& to) const override;
  std::vector<int> Within(const Vec3& p, double radius_m) const override;
  const cad::Model& model() const { return *model_; }

 private:
  std::shared_ptr<const cad::Model> model_;
};

}  // namespace verge::localization
