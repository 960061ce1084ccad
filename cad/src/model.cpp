// Model: feature lines and junctions of a triangle mesh, CGAL AABB trees for ray casts and
// line neighbourhoods, a FLANN k-d tree over the junctions, and the per-view predictions.
//
// Feature edges are found on an edge map built here rather than on a CGAL halfedge mesh,
// because CAD parts are routinely non-manifold (a stiffener standing on a plate, an L
// profile made of two boxes sharing an edge) and halfedge structures need manifold input.
#include "verge/cad/model.hpp"

#include <CGAL/AABB_segment_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <flann/flann.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::cad {

namespace {

using K = CGAL::Simple_cartesian<double>;
using Point = K::Point_3;
using Triangles = std::vector<K::Triangle_3>;
using TrianglePrimitive = CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>;
using TriangleTree = CGAL::AABB_tree<CGAL::AABB_traits<K, TrianglePrimitive>>;
using Segments = std::vector<K::Segment_3>;
using SegmentPrimitive = CGAL::AABB_segment_primitive<K, Segments::const_iterator>;
using SegmentTree = CGAL::AABB_tree<CGAL::AABB_traits<K, SegmentPrimitive>>;
using KdTree = flann::Index<flann::L2_Simple<double>>;

constexpr double kNearPlaneM = 0.02;  // clipping distance in front of the camera

Point ToPoint(const Vec3& v) { return Point(v.x(), v.y(), v.z()); }

// Union-find over 0..n-1.
struct DisjointSets {
  std::vector<int> parent;
  explicit DisjointSets(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int Find(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void Union(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

// Uniform grid hashing of points for "all points within radius": cells of twice the
// radius, so that the neighbours of a point lie in the 2 x 2 x 2 block of cells nearest to
// it (8 look-ups).
struct PointGrid {
  double cell;
  std::unordered_map<long long, std::vector<int>> cells;
  explicit PointGrid(double radius, size_t expected = 0) : cell(2.0 * radius) {
    cells.reserve(expected);
  }
  static long long Key(long long x, long long y, long long z) {
    return (x * 73856093LL) ^ (y * 19349663LL) ^ (z * 83492791LL);
  }
  void Insert(const Vec3& p, int id) {
    cells[Key(static_cast<long long>(std::floor(p.x() / cell)),
              static_cast<long long>(std::floor(p.y() / cell)),
              static_cast<long long>(std::floor(p.z() / cell)))]
        .push_back(id);
  }
  template <typename F>
  void ForNear(const Vec3& p, F&& f) const {
    long long c[3], o[3];
    for (int k = 0; k < 3; ++k) {
      const double q = p[k] / cell;
      c[k] = static_cast<long long>(std::floor(q));
      o[k] = q - std::floor(q) < 0.5 ? -1 : 1;
    }
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz) {
          auto it = cells.find(Key(c[0] + dx * o[0], c[1] + dy * o[1], c[2] + dz * o[2]));
          if (it == cells.end()) continue;
          for (int id : it->second) f(id);
        }
  }
};

// Closest points between segments p0-p1 and q0-q1: parameters s, t in [0, 1].
void ClosestSegmentParams(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1,
                          double* s_out, double* t_out) {
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0, t = 0;
  const double c = d1.dot(r), b = d1.dot(d2);
  const double denom = a * e - b * b;
  s = denom > 1e-300 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  t = (b * s + f) / e;
  if (t < 0) {
    t = 0;
    s = std::clamp(-c / a, 0.0, 1.0);
  } else if (t > 1) {
    t = 1;
    s = std::clamp((b - c) / a, 0.0, 1.0);
  }
  *s_out = s;
  *t_out = t;
}

// Clips the parameter range [*t0, *t1] of p(t) = p + t * d to f(t) = f0 + t * f1 >= 0.
bool ClipHalfSpace(double f0, double f1, double* t0, double* t1) {
  if (std::abs(f1) < 1e-300) return f0 >= 0;
  const double t = -f0 / f1;
  if (f1 > 0) {
    *t0 = std::max(*t0, t);
  } else {
    *t1 = std::min(*t1, t);
  }
  return *t0 <= *t1;
}

// Clips segment [a, b] against the square window [lo, hi] (Liang-Barsky); true if any
// part of it lies inside.
bool SegmentTouchesBox(const Vec2& a, const Vec2& b, const Vec2& lo, const Vec2& hi) {
  double t0 = 0, t1 = 1;
  const Vec2 d = b - a;
  for (int k = 0; k < 2; ++k) {
    if (!ClipHalfSpace(a[k] - lo[k], d[k], &t0, &t1)) return false;
    if (!ClipHalfSpace(hi[k] - a[k], -d[k], &t0, &t1)) return false;
  }
  return true;
}

// The image's bounds in undistorted normalised coordinates (border pixels undistorted),
// widened by 2 %: lines are clipped to this frustum before sampling.
struct ImageBounds {
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
};

ImageBounds NormalizedImageBounds(const CameraIntrinsics& camera) {
  ImageBounds b;
  const int n = 16;
  for (int i = 0; i <= n; ++i) {
    const double u = -0.5 + (camera.width) * i / double(n);
    const double v = -0.5 + (camera.height) * i / double(n);
    for (const Vec2& px : {Vec2(u, -0.5), Vec2(u, camera.height - 0.5), Vec2(-0.5, v),
                           Vec2(camera.width - 0.5, v)}) {
      const Vec2 xn = camera.NormalizedFromPixel(px);
      b.xmin = std::min(b.xmin, xn.x());
      b.xmax = std::max(b.xmax, xn.x());
      b.ymin = std::min(b.ymin, xn.y());
      b.ymax = std::max(b.ymax, xn.y());
    }
  }
  const double mx = 0.02 * (b.xmax - b.xmin), my = 0.02 * (b.ymax - b.ymin);
  b.xmin -= mx;
  b.xmax += mx;
  b.ymin -= my;
  b.ymax += my;
  return b;
}

// A camera placed in the world for one View.
struct PlacedCamera {
  const CameraIntrinsics& camera;
  Pose3 cam_T_world;
  Vec3 centre;  // world
  // Pixel of a world point in front of the near plane and inside the image.
  bool PixelOf(const Vec3& p_world, Vec2* px) const {
    const Vec3 pc = cam_T_world * p_world;
    if (pc.z() < kNearPlaneM) return false;
    const auto pix = camera.Project(pc);
    if (!pix || !camera.InImage(*pix)) return false;
    *px = *pix;
    return true;
  }
};

// A visible run of a line, in its parameter (0 at a, 1 at b).
struct Run {
  double t0, t1;
};

}  // namespace

void ModelOptions::Validate() const {
  VERGE_THROW_IF(!(feature_angle_rad > 0 && feature_angle_rad < kPi),
                 "ModelOptions.feature_angle_rad must be in (0, pi), got " << feature_angle_rad);
  VERGE_THROW_IF(
      !(collinear_angle_rad > 0 && collinear_angle_rad < DegToRad(45.0)),
      "ModelOptions.collinear_angle_rad must be in (0, pi/4), got " << collinear_angle_rad);
  VERGE_THROW_IF(!(min_line_length_m >= 0) || !std::isfinite(min_line_length_m),
                 "ModelOptions.min_line_length_m must be >= 0, got " << min_line_length_m);
  VERGE_THROW_IF(!(merge_tolerance_m >= 0) || !std::isfinite(merge_tolerance_m),
                 "ModelOptions.merge_tolerance_m must be >= 0, got " << merge_tolerance_m);
}

void ViewOptions::Validate() const {
  VERGE_THROW_IF(window_half_size_px <= 0,
                 "ViewOptions.window_half_size_px must be positive, got " << window_half_size_px);
  VERGE_THROW_IF(!(min_segment_px >= 0), "ViewOptions.min_segment_px must be >= 0");
  VERGE_THROW_IF(!(occlusion_epsilon_m >= 0), "ViewOptions.occlusion_epsilon_m must be >= 0");
  VERGE_THROW_IF(!(max_distance_m > 0), "ViewOptions.max_distance_m must be positive");
  VERGE_THROW_IF(!(min_branch_px >= 0), "ViewOptions.min_branch_px must be >= 0");
  VERGE_THROW_IF(!(sample_spacing_px > 0.5 && sample_spacing_px <= 1000),
                 "ViewOptions.sample_spacing_px must be in (0.5, 1000], got " << sample_spacing_px);
  VERGE_THROW_IF(!(min_branch_angle_rad >= 0 && min_branch_angle_rad < DegToRad(90.0)),
                 "ViewOptions.min_branch_angle_rad must be in [0, pi/2)");
  VERGE_THROW_IF(!(contrast_offset_px > 0 && contrast_offset_px <= 100),
                 "ViewOptions.contrast_offset_px must be in (0, 100], got " << contrast_offset_px);
  VERGE_THROW_IF(
      !(contrast_normal_rad >= 0 && contrast_normal_rad < DegToRad(90.0)),
      "ViewOptions.contrast_normal_rad must be in [0, pi/2), got " << contrast_normal_rad);
}

struct Model::Impl {
  TriangleMesh mesh;
  std::vector<FeatureLine> lines;
  std::vector<Junction> junctions;
  std::vector<ModelPart> parts;
  std::vector<int> triangle_parts;
  std::string source;
  Vec3 bbox_min = Vec3::Zero(), bbox_max = Vec3::Zero();
  double tolerance_m = 0;  // merge tolerance actually used

  Triangles triangles;
  TriangleTree tree;
  std::vector<double> junction_xyz;  // FLANN data, n x 3
  std::unique_ptr<KdTree> kdtree;
  // Per line: the parameters (0 at a, 1 at b) of its junctions, sorted.
  std::vector<std::vector<double>> line_junction_params;

  // Stage 6: the AABB tree over the triangles and the k-d tree over the junctions.
  void BuildSearchStructures();
  // Stage 7: the parts (connected pieces of the mesh) and the parts of each junction.
  void FindParts();
  // View: the visible runs of one line (appended to line_runs) and its image segments of
  // at least min_segment_px (appended to result; counted set when there is one).
  // ts_buffer and ok_buffer are scratch.
  void AddLineRuns(const FeatureLine& line, const PlacedCamera& cam, const ImageBounds& bounds,
                   const ViewOptions& options, std::vector<Run>* line_runs, ViewResult* result,
                   char* counted, std::vector<double>* ts_buffer,
                   std::vector<char>* ok_buffer) const;
  // View: the junction as the camera sees it (pixel, visible branches, the segments of its
  // lines and the lines in its window); false when it is not visible with two branches at
  // least min_branch_angle_rad apart.
  bool ViewJunction(const Junction& j, const PlacedCamera& cam,
                    const std::vector<std::vector<Run>>& runs,
                    const std::vector<ImageSegment>& segments, const ViewOptions& options,
                    VisibleJunction* out) const;

  bool SegmentBlocked(const Vec3& from, const Vec3& to) const {
    if (triangles.empty() || (to - from).squaredNorm() == 0) return false;
    return tree.do_intersect(K::Segment_3(ToPoint(from), ToPoint(to)));
  }
  // First hit of the ray from `origin` along `direction`: distance (m) and the unit normal
  // of the triangle hit. False when nothing is hit.
  bool CastWithNormal(const Vec3& origin, const Vec3& direction, double* distance,
                      Vec3* normal) const {
    if (triangles.empty() || direction.squaredNorm() == 0) return false;
    const K::Ray_3 ray(ToPoint(origin), K::Vector_3(direction.x(), direction.y(), direction.z()));
    const auto hit = tree.first_intersection(ray);
    if (!hit) return false;
    const Point* p = boost::get<Point>(&hit->first);
    if (p == nullptr) return false;  // the ray lies in a triangle's plane: no contrast info
    *distance = (Vec3(p->x(), p->y(), p->z()) - origin).norm();
    const K::Triangle_3& t = *hit->second;
    auto v = [&](int i) { return Vec3(t.vertex(i).x(), t.vertex(i).y(), t.vertex(i).z()); };
    const Vec3 n = (v(1) - v(0)).cross(v(2) - v(0));
    if (n.norm() == 0) return false;
    *normal = n.normalized();
    return true;
  }
  // True when the line piece around `p` (direction `d`, world) shows as an edge from the
  // camera at `centre`: on its two sides, `offset_m` away in the image plane, the first
  // surfaces hit differ (one side empty, a normal differing by more than `normal_angle`, or
  // a step out of the other side's plane). A seam between two flush parts does not.
  bool HasContrast(const Vec3& centre, const Vec3& p, const Vec3& d, double offset_m,
                   double cos_normal, double plane_tol_m) const {
    const Vec3 ray = (p - centre).normalized();
    const Vec3 side = ray.cross(d);
    if (side.norm() < 1e-9) return true;  // seen end-on
    const Vec3 s = side.normalized() * offset_m;
    double dist[2];
    Vec3 n[2];
    for (int k = 0; k < 2; ++k) {
      const Vec3 q = p + (k == 0 ? s : Vec3(-s));
      if (!CastWithNormal(centre, q - centre, &dist[k], &n[k])) return true;
    }
    if (std::abs(n[0].dot(n[1])) < cos_normal) return true;
    const Vec3 h0 = centre + dist[0] * (p + s - centre).normalized();
    const Vec3 h1 = centre + dist[1] * (p - s - centre).normalized();
    return std::abs(n[0].dot(h1 - h0)) > plane_tol_m;
  }
  bool Visible(const Vec3& from, const Vec3& to, double eps) const {
    const Vec3 d = to - from;
    const double len = d.norm();
    if (len <= eps) return true;
    return !SegmentBlocked(from, from + d * ((len - eps) / len));
  }
};

Model::Model(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

const TriangleMesh& Model::mesh() const { return impl_->mesh; }
const std::vector<FeatureLine>& Model::lines() const { return impl_->lines; }
const std::vector<Junction>& Model::junctions() const { return impl_->junctions; }
const std::vector<ModelPart>& Model::parts() const { return impl_->parts; }
const std::vector<int>& Model::triangle_parts() const { return impl_->triangle_parts; }
const std::string& Model::source() const { return impl_->source; }
Vec3 Model::bbox_min() const { return impl_->bbox_min; }
Vec3 Model::bbox_max() const { return impl_->bbox_max; }
double Model::tolerance_m() const { return impl_->tolerance_m; }

Model Model::Load(const std::string& path, const ImportOptions& import_options,
                  const ModelOptions& model_options) {
  return FromMesh(ImportMesh(path, import_options), model_options, path);
}

namespace {

// A line by its two end points (m), before it becomes a FeatureLine.
struct RawLine {
  Vec3 a, b;
};

// Stage 1: the mesh with vertices closer than 1e-7 * scale welded (exporters duplicate
// vertices per face or per part) and degenerate triangles dropped.
TriangleMesh WeldVertices(const TriangleMesh& input, double scale) {
  TriangleMesh mesh;
  const double weld = 1e-7 * scale;
  PointGrid grid(weld, input.vertices.size());
  std::vector<int> remap(input.vertices.size());
  for (size_t i = 0; i < input.vertices.size(); ++i) {
    const Vec3& p = input.vertices[i];
    int found = -1;
    grid.ForNear(p, [&](int j) {
      if (found < 0 && (mesh.vertices[j] - p).norm() <= weld) found = j;
    });
    if (found < 0) {
      found = static_cast<int>(mesh.vertices.size());
      mesh.vertices.push_back(p);
      grid.Insert(p, found);
    }
    remap[i] = found;
  }
  const double min_area2 = std::pow(1e-12 * scale * scale, 2);
  for (const auto& f : input.triangles) {
    const std::array<int, 3> g = {remap[f[0]], remap[f[1]], remap[f[2]]};
    if (g[0] == g[1] || g[1] == g[2] || g[0] == g[2]) continue;
    const Vec3 n = (mesh.vertices[g[1]] - mesh.vertices[g[0]])
                       .cross(mesh.vertices[g[2]] - mesh.vertices[g[0]]);
    if (n.squaredNorm() <= min_area2) continue;
    mesh.triangles.push_back(g);
  }
  return mesh;
}

// Stage 2: feature edges (vertex pairs, lo < hi) from an edge map. Around an edge, two
// faces that leave it in the same direction with opposite normals are an internal
// interface of touching parts and cancel; an edge is a feature when what remains is not
// two faces meeting at a dihedral angle below feature_angle_rad (boundaries and
// non-manifold edges are).
std::vector<std::pair<int, int>> FeatureEdges(const TriangleMesh& mesh, double feature_angle_rad) {
  const auto& V = mesh.vertices;
  struct EdgeUse {
    int lo, hi, tri;
    bool forward;  // the triangle runs lo -> hi
  };
  std::vector<EdgeUse> uses;
  uses.reserve(mesh.triangles.size() * 3);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& f = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const int a = f[k], b = f[(k + 1) % 3];
      uses.push_back({std::min(a, b), std::max(a, b), static_cast<int>(t), a < b});
    }
  }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.lo != y.lo ? x.lo < y.lo : x.hi != y.hi ? x.hi < y.hi : x.tri < y.tri;
  });
  std::vector<Vec3> normals(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) normals[t] = mesh.Normal(t);
  const double cos_feature = std::cos(feature_angle_rad);
  std::vector<std::pair<int, int>> feature_edges;
  for (size_t i = 0; i < uses.size();) {
    size_t j = i;
    while (j < uses.size() && uses[j].lo == uses[i].lo && uses[j].hi == uses[i].hi) ++j;
    const Vec3 e = (V[uses[i].hi] - V[uses[i].lo]).normalized();
    // Per face: its normal and the in-plane direction from the edge into the face (a face
    // running lo -> hi lies on the side n x e).
    struct Side {
      Vec3 n, w;
      bool forward;
      bool alive = true;
    };
    std::vector<Side> sides;
    for (size_t k = i; k < j; ++k) {
      Side s;
      s.n = normals[uses[k].tri];
      s.forward = uses[k].forward;
      s.w = s.forward ? Vec3(s.n.cross(e)) : Vec3(-s.n.cross(e));
      sides.push_back(s);
    }
    for (size_t p = 0; p < sides.size(); ++p) {
      for (size_t q = p + 1; q < sides.size(); ++q) {
        if (!sides[p].alive || !sides[q].alive) continue;
        // Same side of the edge, opposite normals: coincident faces back to back.
        if (sides[p].w.dot(sides[q].w) > 0.999 && sides[p].n.dot(sides[q].n) < -0.999) {
          sides[p].alive = sides[q].alive = false;
        }
      }
    }
    std::vector<const Side*> alive;
    for (const Side& s : sides) {
      if (s.alive) alive.push_back(&s);
    }
    bool feature = false;
    if (alive.size() == 2) {
      double c = alive[0]->n.dot(alive[1]->n);
      // Inconsistently oriented neighbours (both run the edge the same way): flip one.
      if (alive[0]->forward == alive[1]->forward) c = -c;
      feature = c < cos_feature;
    } else {
      feature = !alive.empty();
    }
    if (feature) feature_edges.emplace_back(uses[i].lo, uses[i].hi);
    i = j;
  }
  return feature_edges;
}

// Stage 3: chains of collinear feature edges through shared vertices, walked from a seed
// edge while the next edge stays within the collinear angle (cosine cos_collinear) of the
// seed direction and within tol (m) of its line.
std::vector<RawLine> ChainFeatureEdges(const std::vector<Vec3>& V,
                                       const std::vector<std::pair<int, int>>& feature_edges,
                                       double cos_collinear, double tol) {
  std::vector<std::vector<int>> vertex_edges(V.size());
  for (size_t e = 0; e < feature_edges.size(); ++e) {
    vertex_edges[feature_edges[e].first].push_back(static_cast<int>(e));
    vertex_edges[feature_edges[e].second].push_back(static_cast<int>(e));
  }
  std::vector<RawLine> raw;
  std::vector<char> used(feature_edges.size(), 0);
  for (size_t seed = 0; seed < feature_edges.size(); ++seed) {
    if (used[seed]) continue;
    used[seed] = 1;
    const Vec3 p0 = V[feature_edges[seed].first], p1 = V[feature_edges[seed].second];
    const Vec3 dir = (p1 - p0).normalized();
    double t_min = 0, t_max = (p1 - p0).norm();
    // Walk both ways.
    for (int way = 0; way < 2; ++way) {
      int v = way == 0 ? feature_edges[seed].second : feature_edges[seed].first;
      const Vec3 out = way == 0 ? dir : Vec3(-dir);
      while (true) {
        int next = -1;
        double best = cos_collinear;
        for (int e : vertex_edges[v]) {
          if (used[e]) continue;
          const int w =
              feature_edges[e].first == v ? feature_edges[e].second : feature_edges[e].first;
          const double c = (V[w] - V[v]).normalized().dot(out);
          const double off = ((V[w] - p0) - (V[w] - p0).dot(dir) * dir).norm();
          if (c > best && off <= tol) {
            best = c;
            next = e;
          }
        }
        if (next < 0) break;
        used[next] = 1;
        v = feature_edges[next].first == v ? feature_edges[next].second : feature_edges[next].first;
        const double t = (V[v] - p0).dot(dir);
        t_min = std::min(t_min, t);
        t_max = std::max(t_max, t);
      }
    }
    raw.push_back({p0 + t_min * dir, p0 + t_max * dir});
  }
  return raw;
}

// Stage 4: collinear lines that touch or overlap without sharing vertices (separately
// modelled parts) merged, using an AABB tree over the chains; lines shorter than min_len
// (m) dropped.
std::vector<RawLine> MergeCollinearLines(const std::vector<RawLine>& raw, double cos_collinear,
                                         double tol, double min_len) {
  std::vector<RawLine> merged;
  Segments segs;
  segs.reserve(raw.size());
  for (const RawLine& l : raw) segs.emplace_back(ToPoint(l.a), ToPoint(l.b));
  SegmentTree stree(segs.begin(), segs.end());
  stree.build();
  DisjointSets sets(raw.size());
  std::vector<Segments::const_iterator> hits;
  for (size_t i = 0; i < raw.size(); ++i) {
    const Vec3 d = (raw[i].b - raw[i].a).normalized();
    const Vec3 lo = raw[i].a.cwiseMin(raw[i].b).array() - tol;
    const Vec3 hi = raw[i].a.cwiseMax(raw[i].b).array() + tol;
    hits.clear();
    stree.all_intersected_primitives(CGAL::Bbox_3(lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z()),
                                     std::back_inserter(hits));
    for (auto it : hits) {
      const size_t j = static_cast<size_t>(it - segs.cbegin());
      if (j <= i) continue;
      const Vec3 dj = (raw[j].b - raw[j].a).normalized();
      if (std::abs(d.dot(dj)) < cos_collinear) continue;
      auto off = [&](const Vec3& p) { return ((p - raw[i].a) - (p - raw[i].a).dot(d) * d).norm(); };
      if (off(raw[j].a) > tol || off(raw[j].b) > tol) continue;
      const double len = (raw[i].b - raw[i].a).norm();
      const double ta = (raw[j].a - raw[i].a).dot(d), tb = (raw[j].b - raw[i].a).dot(d);
      if (std::max(ta, tb) < -tol || std::min(ta, tb) > len + tol) continue;
      sets.Union(static_cast<int>(i), static_cast<int>(j));
    }
  }
  std::unordered_map<int, std::vector<int>> groups;
  std::vector<int> order;
  for (size_t i = 0; i < raw.size(); ++i) {
    const int r = sets.Find(static_cast<int>(i));
    if (groups[r].empty()) order.push_back(r);
    groups[r].push_back(static_cast<int>(i));
  }
  for (int r : order) {
    const auto& members = groups[r];
    // Direction of the longest member; extent of all end points along it.
    int longest = members[0];
    for (int m : members) {
      if ((raw[m].b - raw[m].a).norm() > (raw[longest].b - raw[longest].a).norm()) longest = m;
    }
    const Vec3 o = raw[longest].a, d = (raw[longest].b - raw[longest].a).normalized();
    double t0 = 0, t1 = 0;
    bool first = true;
    for (int m : members) {
      for (const Vec3& p : {raw[m].a, raw[m].b}) {
        const double t = (p - o).dot(d);
        t0 = first ? t : std::min(t0, t);
        t1 = first ? t : std::max(t1, t);
        first = false;
      }
    }
    if (t1 - t0 < min_len) continue;
    merged.push_back({o + t0 * d, o + t1 * d});
  }
  return merged;
}

// Where two non-collinear lines come within tol of each other (shared end points, an end
// on another line's interior, interior crossings): the midpoint and the two lines.
struct Meet {
  Vec3 p;
  int i, j;
};
std::vector<Meet> LineMeetings(const std::vector<FeatureLine>& lines, double cos_collinear,
                               double tol) {
  Segments segs;
  for (const FeatureLine& l : lines) segs.emplace_back(ToPoint(l.a), ToPoint(l.b));
  SegmentTree stree(segs.begin(), segs.end());
  if (!segs.empty()) stree.build();
  std::vector<Meet> meets;
  std::vector<Segments::const_iterator> hits;
  for (size_t i = 0; i < lines.size(); ++i) {
    const Vec3 lo = lines[i].a.cwiseMin(lines[i].b).array() - tol;
    const Vec3 hi = lines[i].a.cwiseMax(lines[i].b).array() + tol;
    hits.clear();
    stree.all_intersected_primitives(CGAL::Bbox_3(lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z()),
                                     std::back_inserter(hits));
    const Vec3 di = lines[i].direction();
    for (auto it : hits) {
      const size_t j = static_cast<size_t>(it - segs.cbegin());
      if (j <= i) continue;
      if (std::abs(di.dot(lines[j].direction())) >= cos_collinear) continue;
      double s = 0, t = 0;
      ClosestSegmentParams(lines[i].a, lines[i].b, lines[j].a, lines[j].b, &s, &t);
      const Vec3 pi = lines[i].a + s * (lines[i].b - lines[i].a);
      const Vec3 pj = lines[j].a + t * (lines[j].b - lines[j].a);
      if ((pi - pj).norm() > tol) continue;
      meets.push_back({0.5 * (pi + pj), static_cast<int>(i), static_cast<int>(j)});
    }
  }
  return meets;
}

// Stage 5: junctions, the meeting points clustered within tol; each junction's lines and
// branches, each line's junctions and their sorted parameters (0 at a, 1 at b).
void ClusterJunctions(const std::vector<Meet>& meets, double tol,
                      std::vector<FeatureLine>* lines_out, std::vector<Junction>* junctions_out,
                      std::vector<std::vector<double>>* line_junction_params) {
  std::vector<FeatureLine>& lines = *lines_out;
  std::vector<std::vector<double>>& junction_params = *line_junction_params;
  PointGrid grid(tol, meets.size());
  DisjointSets sets(meets.size());
  for (size_t m = 0; m < meets.size(); ++m) {
    grid.ForNear(meets[m].p, [&](int k) {
      if ((meets[k].p - meets[m].p).norm() <= tol) sets.Union(static_cast<int>(m), k);
    });
    grid.Insert(meets[m].p, static_cast<int>(m));
  }
  std::unordered_map<int, int> junction_of_root;
  std::vector<Vec3> sums;
  std::vector<int> counts;
  auto& junctions = *junctions_out;
  for (size_t m = 0; m < meets.size(); ++m) {
    const int r = sets.Find(static_cast<int>(m));
    auto it = junction_of_root.find(r);
    int jid;
    if (it == junction_of_root.end()) {
      jid = static_cast<int>(junctions.size());
      junction_of_root.emplace(r, jid);
      junctions.emplace_back();
      junctions.back().id = jid;
      sums.push_back(Vec3::Zero());
      counts.push_back(0);
    } else {
      jid = it->second;
    }
    sums[jid] += meets[m].p;
    counts[jid] += 1;
    for (int l : {meets[m].i, meets[m].j}) {
      auto& ids = junctions[jid].line_ids;
      if (std::find(ids.begin(), ids.end(), l) == ids.end()) ids.push_back(l);
    }
  }
  junction_params.assign(lines.size(), {});
  for (Junction& j : junctions) {
    j.position = sums[j.id] / counts[j.id];
    std::sort(j.line_ids.begin(), j.line_ids.end());
    for (int l : j.line_ids) {
      FeatureLine& line = lines[l];
      const double len = line.length();
      const double t = (j.position - line.a).dot(line.direction());
      if (t > tol) {
        j.branch_directions.push_back(-line.direction());
        j.branch_line_ids.push_back(l);
      }
      if (t < len - tol) {
        j.branch_directions.push_back(line.direction());
        j.branch_line_ids.push_back(l);
      }
      line.junction_ids.push_back(j.id);
      junction_params[l].push_back(std::clamp(t / len, 0.0, 1.0));
    }
  }
  for (auto& params : junction_params) std::sort(params.begin(), params.end());
}

}  // namespace

void Model::Impl::BuildSearchStructures() {
  const auto& V = mesh.vertices;
  triangles.reserve(mesh.triangles.size());
  for (const auto& f : mesh.triangles) {
    triangles.emplace_back(ToPoint(V[f[0]]), ToPoint(V[f[1]]), ToPoint(V[f[2]]));
  }
  if (!triangles.empty()) {
    tree.insert(triangles.begin(), triangles.end());
    tree.build();
  }
  if (!junctions.empty()) {
    for (const Junction& j : junctions) {
      junction_xyz.insert(junction_xyz.end(), {j.position.x(), j.position.y(), j.position.z()});
    }
    flann::Matrix<double> data(junction_xyz.data(), junctions.size(), 3);
    kdtree = std::make_unique<KdTree>(data, flann::KDTreeSingleIndexParams(8));
    kdtree->buildIndex();
  }
}

void Model::Impl::FindParts() {
  const auto& V = mesh.vertices;
  const auto& F = mesh.triangles;
  // Union-find over vertices: triangles sharing a vertex are one part.
  std::vector<int> parent(V.size());
  std::iota(parent.begin(), parent.end(), 0);
  const auto root = [&](int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (const auto& f : F) {
    parent[root(f[1])] = root(f[0]);
    parent[root(f[2])] = root(f[0]);
  }
  std::unordered_map<int, int> part_of_root;
  triangle_parts.resize(F.size());
  std::vector<double> area;
  for (size_t t = 0; t < F.size(); ++t) {
    const int r = root(F[t][0]);
    auto [it, inserted] = part_of_root.emplace(r, static_cast<int>(parts.size()));
    if (inserted) {
      ModelPart part;
      part.id = it->second;
      part.bbox_min = V[F[t][0]];
      part.bbox_max = V[F[t][0]];
      parts.push_back(part);
      area.push_back(0.0);
    }
    ModelPart& part = parts[it->second];
    triangle_parts[t] = part.id;
    const Vec3& a = V[F[t][0]];
    const Vec3& b = V[F[t][1]];
    const Vec3& c = V[F[t][2]];
    const double w = 0.5 * (b - a).cross(c - a).norm();
    part.centroid += w * (a + b + c) / 3.0;
    area[part.id] += w;
    ++part.triangles;
    for (const Vec3* p : {&a, &b, &c}) {
      part.bbox_min = part.bbox_min.cwiseMin(*p);
      part.bbox_max = part.bbox_max.cwiseMax(*p);
    }
  }
  for (ModelPart& part : parts) {
    part.centroid = area[part.id] > 0 ? Vec3(part.centroid / area[part.id])
                                      : Vec3(0.5 * (part.bbox_min + part.bbox_max));
  }
  // A junction's parts: the triangles within the merge tolerance of it (AABB box query);
  // those with a vertex at it, else all of them.
  if (triangles.empty()) return;
  for (Junction& j : junctions) {
    const Vec3& p = j.position;
    const CGAL::Bbox_3 box(p.x() - tolerance_m, p.y() - tolerance_m, p.z() - tolerance_m,
                           p.x() + tolerance_m, p.y() + tolerance_m, p.z() + tolerance_m);
    std::vector<TrianglePrimitive::Id> near;
    tree.all_intersected_primitives(box, std::back_inserter(near));
    std::vector<int> at_vertex, touching;
    for (const auto& id : near) {
      const size_t t = static_cast<size_t>(id - triangles.begin());
      const int part = triangle_parts[t];
      touching.push_back(part);
      for (int k = 0; k < 3; ++k)
        if ((V[F[t][k]] - p).norm() <= tolerance_m) at_vertex.push_back(part);
    }
    std::vector<int>& chosen = at_vertex.empty() ? touching : at_vertex;
    std::sort(chosen.begin(), chosen.end());
    chosen.erase(std::unique(chosen.begin(), chosen.end()), chosen.end());
    j.parts = chosen;
  }
}

Model Model::FromMesh(TriangleMesh input, const ModelOptions& options, const std::string& source) {
  options.Validate();
  input.Validate(source);
  auto impl = std::make_shared<Impl>();
  impl->source = source;
  input.BoundingBox(&impl->bbox_min, &impl->bbox_max);
  const double diag = (impl->bbox_max - impl->bbox_min).norm();
  const double scale = diag > 0 ? diag : 1.0;
  const double tol = options.merge_tolerance_m > 0 ? options.merge_tolerance_m : 1e-4 * scale;
  impl->tolerance_m = tol;
  const double min_len = options.min_line_length_m > 0 ? options.min_line_length_m : 2.0 * tol;
  const double cos_collinear = std::cos(options.collinear_angle_rad);

  impl->mesh = WeldVertices(input, scale);
  const std::vector<std::pair<int, int>> feature_edges =
      FeatureEdges(impl->mesh, options.feature_angle_rad);
  const std::vector<RawLine> raw =
      ChainFeatureEdges(impl->mesh.vertices, feature_edges, cos_collinear, tol);
  const std::vector<RawLine> merged = MergeCollinearLines(raw, cos_collinear, tol, min_len);
  for (size_t i = 0; i < merged.size(); ++i) {
    FeatureLine l;
    l.id = static_cast<int>(i);
    l.a = merged[i].a;
    l.b = merged[i].b;
    impl->lines.push_back(l);
  }
  ClusterJunctions(LineMeetings(impl->lines, cos_collinear, tol), tol, &impl->lines,
                   &impl->junctions, &impl->line_junction_params);
  impl->BuildSearchStructures();
  impl->FindParts();
  return Model(std::move(impl));
}

double Model::RayCast(const Vec3& origin, const Vec3& direction) const {
  if (impl_->triangles.empty() || direction.squaredNorm() == 0) return -1.0;
  const K::Ray_3 ray(ToPoint(origin), K::Vector_3(direction.x(), direction.y(), direction.z()));
  const auto hit = impl_->tree.first_intersection(ray);
  if (!hit) return -1.0;
  const Point* p = boost::get<Point>(&hit->first);
  Vec3 q;
  if (p != nullptr) {
    q = Vec3(p->x(), p->y(), p->z());
  } else {
    const K::Segment_3* s = boost::get<K::Segment_3>(&hit->first);
    if (s == nullptr) return -1.0;
    const Vec3 a(s->source().x(), s->source().y(), s->source().z());
    const Vec3 b(s->target().x(), s->target().y(), s->target().z());
    q = (a - origin).norm() < (b - origin).norm() ? a : b;
  }
  return (q - origin).norm();
}

bool Model::IsVisible(const Vec3& from, const Vec3& to, double epsilon_m) const {
  return impl_->Visible(from, to, epsilon_m);
}

std::vector<int> Model::JunctionsWithin(const Vec3& p, double radius_m) const {
  std::vector<int> out;
  if (!impl_->kdtree || !(radius_m >= 0)) return out;
  double q[3] = {p.x(), p.y(), p.z()};
  flann::Matrix<double> query(q, 1, 3);
  std::vector<std::vector<size_t>> indices;
  std::vector<std::vector<double>> dists;
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED);
  params.sorted = true;
  impl_->kdtree->radiusSearch(query, indices, dists, static_cast<float>(radius_m * radius_m),
                              params);
  for (size_t i : indices[0]) out.push_back(static_cast<int>(i));
  return out;
}

std::vector<int> Model::NearestJunctions(const Vec3& p, int k) const {
  std::vector<int> out;
  if (!impl_->kdtree || k <= 0) return out;
  k = std::min<int>(k, static_cast<int>(impl_->junctions.size()));
  double q[3] = {p.x(), p.y(), p.z()};
  flann::Matrix<double> query(q, 1, 3);
  std::vector<std::vector<size_t>> indices;
  std::vector<std::vector<double>> dists;
  impl_->kdtree->knnSearch(query, indices, dists, static_cast<size_t>(k),
                           flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED));
  for (size_t i : indices[0]) out.push_back(static_cast<int>(i));
  return out;
}

void Model::Impl::AddLineRuns(const FeatureLine& line, const PlacedCamera& cam,
                              const ImageBounds& bounds, const ViewOptions& options,
                              std::vector<Run>* line_runs, ViewResult* result, char* counted,
                              std::vector<double>* ts_buffer, std::vector<char>* ok_buffer) const {
  const CameraIntrinsics& camera = cam.camera;
  const Pose3& cam_T_world = cam.cam_T_world;
  const Vec3& centre = cam.centre;
  const double eps = options.occlusion_epsilon_m;
  const double cos_contrast = std::cos(options.contrast_normal_rad);
  const double xmin = bounds.xmin, xmax = bounds.xmax, ymin = bounds.ymin, ymax = bounds.ymax;
  std::vector<double>& ts = *ts_buffer;
  std::vector<char>& ok = *ok_buffer;
  const Vec3 ca = cam_T_world * line.a, cb = cam_T_world * line.b;
  const Vec3 d = cb - ca;
  double t0 = 0, t1 = 1;
  bool in = ClipHalfSpace(ca.z() - kNearPlaneM, d.z(), &t0, &t1) &&
            ClipHalfSpace(options.max_distance_m - ca.z(), -d.z(), &t0, &t1) &&
            ClipHalfSpace(ca.x() - xmin * ca.z(), d.x() - xmin * d.z(), &t0, &t1) &&
            ClipHalfSpace(xmax * ca.z() - ca.x(), xmax * d.z() - d.x(), &t0, &t1) &&
            ClipHalfSpace(ca.y() - ymin * ca.z(), d.y() - ymin * d.z(), &t0, &t1) &&
            ClipHalfSpace(ymax * ca.z() - ca.y(), ymax * d.z() - d.y(), &t0, &t1);
  if (!in) return;
  // Sample count from the projected length (undistorted pinhole is enough for that).
  auto pinhole = [&](double t) {
    const Vec3 p = ca + t * d;
    return Vec2(camera.fx * p.x() / p.z(), camera.fy * p.y() / p.z());
  };
  const double len_px = (pinhole(t1) - pinhole(t0)).norm();
  const int n =
      std::clamp(static_cast<int>(std::ceil(len_px / options.sample_spacing_px)), 1, 4096);
  ts.clear();
  for (int k = 0; k <= n; ++k) ts.push_back(t0 + (t1 - t0) * k / n);
  for (double tj : line_junction_params[line.id]) {
    if (tj > t0 && tj < t1) ts.push_back(tj);
  }
  std::sort(ts.begin(), ts.end());
  auto sample_ok = [&](double t) {
    const Vec3 p = line.a + t * (line.b - line.a);
    Vec2 px;
    if (!cam.PixelOf(p, &px)) return false;
    if ((p - centre).norm() > options.max_distance_m) return false;
    return Visible(centre, p, eps);
  };
  ok.assign(ts.size(), 0);
  for (size_t k = 0; k < ts.size(); ++k) ok[k] = sample_ok(ts[k]) ? 1 : 0;
  // Refines a transition between an ok parameter and a failing one by bisection.
  auto refine = [&](double good, double bad) {
    for (int it = 0; it < 5; ++it) {
      const double mid = 0.5 * (good + bad);
      (sample_ok(mid) ? good : bad) = mid;
    }
    return good;
  };
  for (size_t k = 0; k < ts.size();) {
    if (!ok[k]) {
      ++k;
      continue;
    }
    size_t e = k;
    while (e + 1 < ts.size() && ok[e + 1]) ++e;
    const double ra = k > 0 ? refine(ts[k], ts[k - 1]) : ts[k];
    const double rb = e + 1 < ts.size() ? refine(ts[e], ts[e + 1]) : ts[e];
    Vec2 pa, pb;
    const bool has_a = cam.PixelOf(line.a + ra * (line.b - line.a), &pa);
    const bool has_b = cam.PixelOf(line.a + rb * (line.b - line.a), &pb);
    // A run with no contrast (a seam between flush parts) is not an image line: tested
    // at a quarter, half and three quarters of it, the majority decides.
    bool contrast = true;
    if (has_a && has_b && options.require_contrast) {
      int votes = 0;
      for (double f : {0.25, 0.5, 0.75}) {
        const Vec3 p = line.a + (ra + f * (rb - ra)) * (line.b - line.a);
        const double depth = std::max(kNearPlaneM, (cam_T_world * p).z());
        const double offset = options.contrast_offset_px / camera.fx * depth;
        votes += HasContrast(centre, p, line.direction(), offset, cos_contrast,
                             std::max(eps, 2e-3 * depth))
                     ? 1
                     : 0;
      }
      contrast = votes >= 2;
    }
    if (has_a && has_b && contrast) {
      line_runs->push_back({ra, rb});
      if ((pb - pa).norm() >= options.min_segment_px) {
        result->segments.push_back({line.id, pa, pb});
        *counted = 1;
      }
    }
    k = e + 1;
  }
}

bool Model::Impl::ViewJunction(const Junction& j, const PlacedCamera& cam,
                               const std::vector<std::vector<Run>>& runs,
                               const std::vector<ImageSegment>& segments,
                               const ViewOptions& options, VisibleJunction* out) const {
  const double sin_branch = std::sin(options.min_branch_angle_rad);
  const double h = options.window_half_size_px;
  const Vec3 pc = cam.cam_T_world * j.position;
  if (pc.z() < kNearPlaneM || pc.norm() > options.max_distance_m) return false;
  const auto pix = cam.camera.Project(pc);
  if (!pix || !cam.camera.InImage(*pix)) return false;
  if (!Visible(cam.centre, j.position, options.occlusion_epsilon_m)) return false;
  VisibleJunction& vj = *out;
  vj.junction_id = j.id;
  vj.pixel = *pix;
  vj.p_in_cam = pc;
  vj.depth_m = pc.z();
  for (size_t b = 0; b < j.branch_line_ids.size(); ++b) {
    const int l = j.branch_line_ids[b];
    const FeatureLine& line = lines[l];
    const double len = line.length();
    const double tj = std::clamp((j.position - line.a).dot(line.direction()) / len, 0.0, 1.0);
    const bool towards_b = j.branch_directions[b].dot(line.direction()) > 0;
    const double slack = 2.0 * tolerance_m / len;
    double end = tj;
    for (const Run& r : runs[l]) {
      if (r.t0 - slack <= tj && tj <= r.t1 + slack) end = towards_b ? r.t1 : r.t0;
    }
    if (towards_b ? end <= tj : end >= tj) continue;
    Vec2 pe;
    if (!cam.PixelOf(line.a + end * (line.b - line.a), &pe)) continue;
    const double length_px = (pe - vj.pixel).norm();
    if (length_px < options.min_branch_px || length_px <= 0) continue;
    // Local image direction: a point a short way along the branch (<= 1/4 of it).
    const double step = 0.25 * (end - tj);
    Vec2 pn;
    Vec2 dir = (pe - vj.pixel) / length_px;
    if (cam.PixelOf(line.a + (tj + step) * (line.b - line.a), &pn) && (pn - vj.pixel).norm() > 0) {
      dir = (pn - vj.pixel).normalized();
    }
    vj.branch_line_ids.push_back(l);
    vj.branch_directions_px.push_back(dir);
    vj.branch_lengths_px.push_back(length_px);
  }
  bool two = false;
  for (size_t p = 0; p < vj.branch_directions_px.size() && !two; ++p) {
    for (size_t q = p + 1; q < vj.branch_directions_px.size(); ++q) {
      const Vec2& a = vj.branch_directions_px[p];
      const Vec2& c = vj.branch_directions_px[q];
      if (std::abs(a.x() * c.y() - a.y() * c.x()) > sin_branch) {
        two = true;
        break;
      }
    }
  }
  if (!two) return false;
  const Vec2 lo = vj.pixel.array() - h, hi = vj.pixel.array() + h;
  std::vector<int> in_window;
  for (const ImageSegment& s : segments) {
    if (std::find(j.line_ids.begin(), j.line_ids.end(), s.line_id) != j.line_ids.end()) {
      vj.segments.push_back(s);
    }
    if (SegmentTouchesBox(s.a, s.b, lo, hi) &&
        std::find(in_window.begin(), in_window.end(), s.line_id) == in_window.end()) {
      in_window.push_back(s.line_id);
    }
  }
  vj.lines_in_window = static_cast<int>(in_window.size());
  return true;
}

ViewResult Model::View(const CameraIntrinsics& camera, const Pose3& world_T_cam,
                       const ViewOptions& options) const {
  options.Validate();
  camera.Validate("View: camera");
  const Impl& m = *impl_;
  ViewResult result;
  const PlacedCamera cam{camera, world_T_cam.inverse(), world_T_cam.translation()};
  const ImageBounds bounds = NormalizedImageBounds(camera);
  std::vector<std::vector<Run>> runs(m.lines.size());
  std::vector<char> line_counted(m.lines.size(), 0);
  std::vector<double> ts;
  std::vector<char> ok;
  for (const FeatureLine& line : m.lines) {
    m.AddLineRuns(line, cam, bounds, options, &runs[line.id], &result, &line_counted[line.id], &ts,
                  &ok);
  }
  for (char c : line_counted) result.lines_in_image += c;
  for (const Junction& j : m.junctions) {
    VisibleJunction vj;
    if (m.ViewJunction(j, cam, runs, result.segments, options, &vj)) {
      result.junctions.push_back(std::move(vj));
    }
  }
  return result;
}

}  // namespace verge::cad
