// The CAD model as verge uses it: the mesh, its feature lines and junctions, and the
// queries a camera needs (visibility, predicted lines per view, neighbourhoods).
// No assimp, CGAL or FLANN type appears here (pimpl).
// Thread safety: a Model is immutable after construction; every const method may be
// called from several threads at once.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "verge/cad/import.hpp"
#include "verge/cad/mesh.hpp"
#include "verge/common/camera.hpp"
#include "verge/common/geometry.hpp"
#include "verge/common/units.hpp"

namespace verge::cad {

// A straight feature line of the model: a maximal chain of collinear feature edges.
struct FeatureLine {
  int id = -1;
  Vec3 a = Vec3::Zero();  // end points, world frame, metres
  Vec3 b = Vec3::Zero();
  std::vector<int> junction_ids;  // junctions on this line
  double length() const { return (b - a).norm(); }
  Vec3 direction() const { return (b - a).normalized(); }
};

// A point where two or more non-collinear feature lines meet.
struct Junction {
  int id = -1;
  Vec3 position = Vec3::Zero();  // world frame, metres
  std::vector<int> line_ids;     // lines through (or ending at) the junction
  // One unit direction per branch leaving the junction along a line (a line that passes
  // through gives two opposite branches, a line that ends here one).
  std::vector<Vec3> branch_directions;
  std::vector<int> branch_line_ids;  // line id of each branch
  // The parts (ModelPart::id) the junction belongs to: those with a vertex at it (a corner
  // of a plate, the end of a stiffener), else those whose surface passes through it (two
  // lines crossing on a face). Sorted; several where parts meet at one corner.
  std::vector<int> parts;
};

// A part of the model: a connected piece of the mesh (triangles sharing vertices after
// welding), as a plate, a stiffener or a bracket is modelled. Parts that share vertices
// exactly are one part.
struct ModelPart {
  int id = -1;
  Vec3 centroid = Vec3::Zero();  // area-weighted centroid of its surface, world, metres
  Vec3 bbox_min = Vec3::Zero();  // world, metres
  Vec3 bbox_max = Vec3::Zero();
  int triangles = 0;
};

struct ModelOptions {
  // An edge is a feature edge when its dihedral angle (between face normals) exceeds this.
  double feature_angle_rad = DegToRad(30.0);  // rad (30 deg)
  // Edges within this angle are collinear and merge into one line.
  double collinear_angle_rad = DegToRad(0.5);  // rad (0.5 deg)
  // Lines shorter than this are ignored (metres; 0 = relative to the model size).
  double min_line_length_m = 0.0;
  // Distance below which end points, lines and junctions are taken to touch (T junctions of
  // separately modelled parts, duplicate junctions). Metres; 0 = 1e-4 of the bounding-box
  // diagonal (0.5 mm for the mockup).
  double merge_tolerance_m = 0.0;
  void Validate() const;
};

struct ViewOptions {
  int window_half_size_px = 48;       // half side of the square window around each junction
  double min_segment_px = 8.0;        // visible pieces of lines shorter than this are not counted
  double occlusion_epsilon_m = 2e-3;  // a hit closer than this to the target is not occlusion
  double max_distance_m = 1e9;
  double min_branch_px = 10.0;  // a junction needs >= 2 branches at least this long in view
  // ... whose image directions differ by at least this angle (not along one image line).
  double min_branch_angle_rad = DegToRad(10.0);  // rad (10 deg)
  // Spacing of the occlusion samples along each line (pixels); transitions between a
  // visible and a hidden sample are refined by bisection to 1/32 of this.
  double sample_spacing_px = 8.0;
  // Only lines with contrast are image lines: on the two sides of a visible piece,
  // contrast_offset_px away in the image, the surfaces seen must differ (nothing on one
  // side, normals more than contrast_normal_rad apart, or a step in depth). A seam between
  // two flush parts (a stiffener flush with a frame) is a CAD line no camera sees.
  bool require_contrast = true;
  double contrast_offset_px = 2.5;
  double contrast_normal_rad = DegToRad(5.0);  // rad (5 deg)
  void Validate() const;
};

// A visible piece of a feature line in the image, after clipping and occlusion.
struct ImageSegment {
  int line_id = -1;
  Vec2 a = Vec2::Zero();  // pixels (distorted, as the camera sees them)
  Vec2 b = Vec2::Zero();
};

struct VisibleJunction {
  int junction_id = -1;
  Vec2 pixel = Vec2::Zero();  // predicted pixel (with distortion)
  Vec3 p_in_cam = Vec3::Zero();
  double depth_m = 0.0;
  // Visible image branches leaving the junction: unit image direction and visible length.
  std::vector<int> branch_line_ids;
  std::vector<Vec2> branch_directions_px;
  std::vector<double> branch_lengths_px;
  // Visible segments of its own lines (the ones through the junction).
  std::vector<ImageSegment> segments;
  // Distinct lines with a visible piece inside the window around the junction
  // (the paper's Hough threshold for a window search).
  int lines_in_window = 0;
};

struct ViewResult {
  std::vector<VisibleJunction> junctions;  // in the image, in front, not occluded
  std::vector<ImageSegment> segments;      // every visible line piece in the image
  int lines_in_image = 0;                  // distinct lines with a visible piece
};

class Model {
 public:
  // Builds features, junctions and the search structures. Throws verge::Error when the mesh
  // is invalid (naming `source`).
  static Model FromMesh(TriangleMesh mesh, const ModelOptions& options = {},
                        const std::string& source = "mesh");
  // ImportMesh + FromMesh.
  static Model Load(const std::string& path, const ImportOptions& import_options = {},
                    const ModelOptions& model_options = {});

  const TriangleMesh& mesh() const;
  const std::vector<FeatureLine>& lines() const;
  const std::vector<Junction>& junctions() const;
  const std::vector<ModelPart>& parts() const;
  // The part of every triangle of mesh(), in mesh().triangles order.
  const std::vector<int>& triangle_parts() const;
  const std::string& source() const;
  Vec3 bbox_min() const;
  Vec3 bbox_max() const;
  // The merge tolerance used (ModelOptions::merge_tolerance_m or its default), metres.
  double tolerance_m() const;

  // First hit of the ray origin + s * direction (direction need not be unit), s > 0, as the
  // distance s * |direction| in metres; negative when nothing is hit. AABB tree.
  double RayCast(const Vec3& origin, const Vec3& direction) const;
  // True when the open segment from `from` to `to` hits no triangle farther than
  // `epsilon_m` from `to` (i.e. `to` is seen from `from`).
  bool IsVisible(const Vec3& from, const Vec3& to, double epsilon_m = 2e-3) const;

  // FLANN index over junction positions.
  std::vector<int> JunctionsWithin(const Vec3& p, double radius_m) const;
  std::vector<int> NearestJunctions(const Vec3& p, int k) const;

  // What a camera at world_T_cam with `camera` intrinsics sees.
  ViewResult View(const CameraIntrinsics& camera, const Pose3& world_T_cam,
                  const ViewOptions& options = {}) const;

 private:
  struct Impl;
  explicit Model(std::shared_ptr<const Impl> impl);
  std::shared_ptr<const Impl> impl_;
};

}  // namespace verge::cad
