#include "verge/simulation/renderer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <unordered_map>

#include "verge/common/error.hpp"

namespace verge::simulation {

void RenderOptions::Validate() const {
  VERGE_THROW_IF(supersample < 1 || supersample > 8,
                 "render.supersample: " << supersample << " is not in 1..8");
  auto check = [](double v, const char* name, double lo, double hi) {
    VERGE_THROW_IF(!std::isfinite(v) || v < lo || v > hi,
                   "render." << name << ": " << v << " is not in [" << lo << ", " << hi << "]");
  };
  check(image_noise_sigma, "image_noise_sigma", 0.0, 100.0);
  check(blur_sigma_px, "blur_sigma_px", 0.0, 20.0);
  check(background, "background", 0.0, 255.0);
  check(albedo, "albedo", 0.0, 1.0);
  check(ambient, "ambient", 0.0, 1000.0);
  check(lamp, "lamp", 0.0, 1000.0);
  check(specular, "specular", 0.0, 1000.0);
  check(shininess, "shininess", 1.0, 1000.0);
  check(fill, "fill", 0.0, 1000.0);
  check(lamp_reference_distance_m, "lamp_reference_distance_m", 0.0, 1e6);
  check(near_m, "near_m", 1e-4, 10.0);
  check(target_white, "target_white", 0.0, 1.0);
  check(target_black, "target_black", 0.0, 1.0);
  VERGE_THROW_IF(!AllFinite(fill_direction_world) || fill_direction_world.norm() < 1e-9,
                 "render.fill_direction: must be a finite non-zero vector");
}

// ---------------------------------------------------------------------------------------
// PlanarTarget

std::vector<Vec3> PlanarTarget::FeaturePoints() const {
  std::vector<Vec3> points;
  if (kind == Kind::kCheckerboard) {
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) points.emplace_back(c * square_m, r * square_m, 0.0);
    }
  } else {
    for (int i = -1; i <= 1; ++i) points.emplace_back(i * cross_spacing_m, 0.0, 0.0);
  }
  return points;
}

void PlanarTarget::Extent(Vec2* min, Vec2* max) const {
  if (kind == Kind::kCheckerboard) {
    // (cols+1) x (rows+1) squares from -square to cols*square, plus one square of margin.
    *min = Vec2(-2.0 * square_m, -2.0 * square_m);
    *max = Vec2((cols + 1) * square_m, (rows + 1) * square_m);
  } else {
    const double half_w = cross_spacing_m + 2.0 * cross_arm_m;
    *min = Vec2(-half_w, -2.0 * cross_arm_m);
    *max = Vec2(half_w, 2.0 * cross_arm_m);
  }
}

double PlanarTarget::AlbedoAt(double x, double y, const RenderOptions& o) const {
  Vec2 lo, hi;
  Extent(&lo, &hi);
  if (x < lo.x() || y < lo.y() || x > hi.x() || y > hi.y()) return -1.0;
  if (kind == Kind::kCheckerboard) {
    const double i = std::floor(x / square_m), j = std::floor(y / square_m);
    const bool in_board = i >= -1 && j >= -1 && i <= cols - 1 && j <= rows - 1;
    if (!in_board) return o.target_white;
    const bool black = (static_cast<long long>(i + j) & 1) == 0;
    return black ? o.target_black : o.target_white;
  }
  const double half_w = 0.5 * cross_width_m;
  for (int k = -1; k <= 1; ++k) {
    const double dx = x - k * cross_spacing_m;
    const bool horizontal = std::abs(y) <= half_w && std::abs(dx) <= cross_arm_m;
    const bool vertical = std::abs(dx) <= half_w && std::abs(y) <= cross_arm_m;
    if (horizontal || vertical) return o.target_black;
  }
  return o.target_white;
}

void PlanarTarget::Validate(const std::string& what) const {
  if (kind == Kind::kCheckerboard) {
    VERGE_THROW_IF(
        rows < 2 || cols < 2 || rows > 1000 || cols > 1000,
        what << ": checkerboard needs 2..1000 inner corners per side, has " << rows << "x" << cols);
    VERGE_THROW_IF(!(square_m > 0 && std::isfinite(square_m)),
                   what << ": square_m must be positive");
  } else {
    VERGE_THROW_IF(!(cross_spacing_m > 0 && cross_arm_m > 0 && cross_width_m > 0 &&
                     std::isfinite(cross_spacing_m + cross_arm_m + cross_width_m)),
                   what << ": cross sizes must be positive");
    VERGE_THROW_IF(cross_width_m >= cross_arm_m || cross_arm_m >= 0.5 * cross_spacing_m,
                   what << ": need cross_width_m < cross_arm_m < cross_spacing_m / 2");
  }
  VERGE_THROW_IF(!AllFinite(world_T_target.matrix()), what << ": pose is not finite");
}

// ---------------------------------------------------------------------------------------
// Renderer

namespace {

// The supersampled ideal pinhole canvas that covers the undistorted footprint of a camera,
// and the remap tables from output (distorted) pixels to canvas coordinates.
struct CanvasSetup {
  CameraIntrinsics camera;  // the key
  int supersample = 0;
  int width = 0, height = 0;              // canvas, supersampled pixels
  double fx = 0, fy = 0, cx = 0, cy = 0;  // canvas pinhole
  cv::Mat map_x, map_y;  // CV_32F, output size: canvas coordinates after the box filter
  // Sample pattern ("n-rooks"): canvas sample (x, y) sits at (x + jitter[y % s],
  // y + jitter[x % s]), jitter[k] = (k + 0.5) / s - 0.5. The s^2 samples of an output pixel
  // then have s^2 distinct x and y positions, so an axis-aligned edge's coverage is
  // resolved to 1/s^2 px instead of 1/s; the mean offset is zero.
  std::vector<double> jitter;
};

bool SameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

std::shared_ptr<const CanvasSetup> MakeCanvas(const CameraIntrinsics& cam, int s) {
  auto setup = std::make_shared<CanvasSetup>();
  setup->camera = cam;
  setup->supersample = s;
  // Undistorted normalised coordinates of every output pixel (with distortion, the
  // footprint is not the image rectangle).
  cv::Mat xn(cam.height, cam.width, CV_64FC2);
  double umin = -0.5, umax = cam.width - 0.5, vmin = -0.5, vmax = cam.height - 0.5;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Vec2 n = cam.NormalizedFromPixel(Vec2(u, v));
      xn.at<cv::Vec2d>(v, u) = cv::Vec2d(n.x(), n.y());
      const double pu = cam.fx * n.x() + cam.cx, pv = cam.fy * n.y() + cam.cy;
      umin = std::min(umin, pu - 0.5);
      umax = std::max(umax, pu + 0.5);
      vmin = std::min(vmin, pv - 0.5);
      vmax = std::max(vmax, pv + 0.5);
    }
  }
  // Limit the canvas to twice the image in each direction (wild distortion).
  umin = std::max(umin, -0.5 * cam.width);
  vmin = std::max(vmin, -0.5 * cam.height);
  umax = std::min(umax, 1.5 * cam.width);
  vmax = std::min(vmax, 1.5 * cam.height);
  // Native canvas pixels ox..ox+wn-1 (ideal pinhole with the camera's fx, fy, cx, cy), two
  // pixels of margin for the filters.
  const int ox = static_cast<int>(std::floor(umin)) - 2;
  const int oy = static_cast<int>(std::floor(vmin)) - 2;
  const int wn = static_cast<int>(std::ceil(umax)) + 3 - ox;
  const int hn = static_cast<int>(std::ceil(vmax)) + 3 - oy;
  setup->width = wn * s;
  setup->height = hn * s;
  for (int k = 0; k < s; ++k) setup->jitter.push_back((k + 0.5) / s - 0.5);
  // Native continuous u -> canvas U = s * (u - ox + 0.5) - 0.5 (pixel centres at integers).
  setup->fx = s * cam.fx;
  setup->fy = s * cam.fy;
  setup->cx = s * (cam.cx - ox + 0.5) - 0.5;
  setup->cy = s * (cam.cy - oy + 0.5) - 0.5;
  // An even box filter (cv::blur, default anchor) averages samples i - s/2 .. i + s/2 - 1,
  // centred at i - 0.5: sample half a pixel further.
  const double shift = (s % 2 == 0) ? 0.5 : 0.0;
  setup->map_x.create(cam.height, cam.width, CV_32F);
  setup->map_y.create(cam.height, cam.width, CV_32F);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const cv::Vec2d n = xn.at<cv::Vec2d>(v, u);
      setup->map_x.at<float>(v, u) = static_cast<float>(setup->fx * n[0] + setup->cx + shift);
      setup->map_y.at<float>(v, u) = static_cast<float>(setup->fy * n[1] + setup->cy + shift);
    }
  }
  return setup;
}

// Camera-frame vertex after near clipping.
struct ClipVertex {
  Vec3 p;
};

// Depth (1/z) and surface id per canvas sample.
struct Buffers {
  int width = 0, height = 0;
  std::vector<float>& inv_z;
  std::vector<std::int32_t>& id;
};

// Per-face shading terms of a render: the normal in the camera frame, turned towards the
// camera, and albedo * (ambient + fill) (the fill light is constant over a planar face).
struct FaceShading {
  std::vector<Eigen::Vector3f> n_cam;
  std::vector<float> base;
};

// Per-target shading terms of a render.
struct TargetShade {
  Pose3 target_T_cam;
  Vec3 n_cam;   // plate normal in the camera frame
  double d;     // plane: n_cam . p = d
  double fill;  // fill term of the printed side
};

}  // namespace

// Per-render scratch memory, pooled so that big buffers are not re-faulted every frame.
struct Scratch {
  std::vector<float> inv_z;
  std::vector<std::int32_t> id;
  std::vector<Vec3> vcam;
  std::vector<std::pair<double, std::int32_t>> order;
  cv::Mat canvas, boxed, image;
};

struct Renderer::Impl {
  std::shared_ptr<const cad::TriangleMesh> mesh;
  RenderOptions options;
  std::vector<Vec3> normals_world;  // per triangle
  // Per triangle: index of its closed, consistently oriented component (-1: open part).
  // Such a solid cannot be seen from behind unless the camera is inside it, so its back
  // faces are culled when the camera is outside the component's bounding box.
  std::vector<std::int32_t> component;
  std::vector<Eigen::AlignedBox3d> component_box;
  // +1 when the component's normals point outwards (positive signed volume), -1 inwards.
  std::vector<double> component_orientation;
  std::vector<float> specular_table;  // cos^shininess at cos = i / kSpecularSteps
  std::mutex scratch_mutex;
  std::vector<std::unique_ptr<Scratch>> scratch_pool;
  std::mutex cache_mutex;
  std::vector<std::shared_ptr<const CanvasSetup>> cache;  // a few recently used cameras

  std::shared_ptr<const CanvasSetup> Canvas(const CameraIntrinsics& cam) {
    {
      std::lock_guard<std::mutex> lock(cache_mutex);
      for (const auto& c : cache) {
        if (c->supersample == options.supersample && SameCamera(c->camera, cam)) return c;
      }
    }
    auto setup = MakeCanvas(cam, options.supersample);
    std::lock_guard<std::mutex> lock(cache_mutex);
    cache.push_back(setup);
    if (cache.size() > 8) cache.erase(cache.begin());
    return setup;
  }

  std::unique_ptr<Scratch> AcquireScratch() {
    std::lock_guard<std::mutex> lock(scratch_mutex);
    if (scratch_pool.empty()) return std::make_unique<Scratch>();
    std::unique_ptr<Scratch> s = std::move(scratch_pool.back());
    scratch_pool.pop_back();
    return s;
  }
  void ReleaseScratch(std::unique_ptr<Scratch> s) {
    std::lock_guard<std::mutex> lock(scratch_mutex);
    if (scratch_pool.size() < 4) scratch_pool.push_back(std::move(s));
  }

  // The steps of Renderer::Render (defined below it).
  // Step 1, the mesh: camera-frame vertices into scratch->vcam, back faces of closed solids
  // the camera is outside of culled, the rest rasterised front to back with ids 0..ntri-1.
  void RasteriseMesh(const Pose3& world_T_cam, const CanvasSetup& cs, Scratch* scratch,
                     Buffers* buf) const;
  // Step 2, per face: the shading terms for a camera at cam_T_world (vcam from step 1).
  FaceShading ShadeFaces(const Mat3& cam_R_world, const std::vector<Vec3>& vcam) const;
  // Step 2: every canvas sample's grey (before pixel integration) into scratch->canvas.
  void ShadeCanvas(const Pose3& cam_T_world, const CanvasSetup& cs,
                   const std::vector<PlanarTarget>& targets, const Buffers& buf,
                   Scratch* scratch) const;
};

namespace {
constexpr int kSpecularSteps = 4096;

// Finds the closed, consistently oriented components (every directed edge (a, b) appears
// exactly once and its twin (b, a) exactly once): component index per triangle (-1 for
// triangles of open or non-manifold parts) and the components' bounding boxes.
void ClosedComponents(const cad::TriangleMesh& mesh, std::vector<std::int32_t>* component,
                      std::vector<Eigen::AlignedBox3d>* boxes, std::vector<double>* orientation) {
  const size_t n = mesh.num_triangles();
  std::unordered_map<std::uint64_t, std::int64_t> edge_owner;  // directed edge -> triangle
  edge_owner.reserve(3 * n);
  std::vector<char> ok(n, 1);
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
           static_cast<std::uint32_t>(b);
  };
  for (size_t t = 0; t < n; ++t) {
    const auto& tri = mesh.triangles[t];
    for (int i = 0; i < 3; ++i) {
      const auto [it, inserted] = edge_owner.emplace(key(tri[i], tri[(i + 1) % 3]), t);
      if (!inserted) {  // duplicated directed edge: non-manifold or inconsistent
        ok[t] = 0;
        ok[it->second] = 0;
      }
    }
  }
  // Union-find over twin edges.
  std::vector<size_t> parent(n);
  for (size_t t = 0; t < n; ++t) parent[t] = t;
  auto find = [&](size_t t) {
    while (parent[t] != t) t = parent[t] = parent[parent[t]];
    return t;
  };
  for (size_t t = 0; t < n; ++t) {
    const auto& tri = mesh.triangles[t];
    for (int i = 0; i < 3; ++i) {
      const auto it = edge_owner.find(key(tri[(i + 1) % 3], tri[i]));
      if (it == edge_owner.end()) {
        ok[t] = 0;  // boundary edge: the component is open
        continue;
      }
      parent[find(t)] = find(static_cast<size_t>(it->second));
    }
  }
  std::vector<char> component_ok(n, 1);
  for (size_t t = 0; t < n; ++t) {
    if (!ok[t]) component_ok[find(t)] = 0;
  }
  std::unordered_map<size_t, std::int32_t> index;
  component->assign(n, -1);
  boxes->clear();
  std::vector<double> volume;
  for (size_t t = 0; t < n; ++t) {
    const size_t root = find(t);
    if (!component_ok[root]) continue;
    auto it = index.find(root);
    if (it == index.end()) {
      it = index.emplace(root, static_cast<std::int32_t>(boxes->size())).first;
      boxes->emplace_back();
      volume.push_back(0.0);
    }
    (*component)[t] = it->second;
    const auto& tri = mesh.triangles[t];
    for (int i = 0; i < 3; ++i) (*boxes)[it->second].extend(mesh.vertices[tri[i]]);
    volume[it->second] +=
        mesh.vertices[tri[0]].dot(mesh.vertices[tri[1]].cross(mesh.vertices[tri[2]]));
  }
  orientation->clear();
  for (double v : volume) orientation->push_back(v >= 0 ? 1.0 : -1.0);
}

std::vector<float> SpecularTable(double shininess) {
  std::vector<float> t(kSpecularSteps + 2);
  for (int i = 0; i <= kSpecularSteps + 1; ++i) {
    t[i] = static_cast<float>(
        std::pow(std::min(1.0, static_cast<double>(i) / kSpecularSteps), shininess));
  }
  return t;
}
}  // namespace

Renderer::Renderer(std::shared_ptr<const cad::TriangleMesh> mesh, RenderOptions options)
    : impl_(std::make_shared<Impl>()) {
  VERGE_THROW_IF(!mesh, "Renderer: null mesh");
  options.Validate();
  mesh->Validate("Renderer mesh");
  impl_->mesh = std::move(mesh);
  impl_->options = options;
  impl_->options.fill_direction_world.normalize();
  impl_->normals_world.resize(impl_->mesh->num_triangles());
  for (size_t t = 0; t < impl_->mesh->num_triangles(); ++t) {
    impl_->normals_world[t] = impl_->mesh->Normal(t);
  }
  impl_->specular_table = SpecularTable(impl_->options.shininess);
  ClosedComponents(*impl_->mesh, &impl_->component, &impl_->component_box,
                   &impl_->component_orientation);
}

Renderer::~Renderer() = default;
Renderer::Renderer(const Renderer& other) : impl_(std::make_shared<Impl>()) {
  impl_->mesh = other.impl_->mesh;
  impl_->options = other.impl_->options;
  impl_->normals_world = other.impl_->normals_world;
  impl_->specular_table = other.impl_->specular_table;
  impl_->component = other.impl_->component;
  impl_->component_box = other.impl_->component_box;
  impl_->component_orientation = other.impl_->component_orientation;
}
Renderer& Renderer::operator=(const Renderer& other) {
  if (this != &other) *this = Renderer(other);
  return *this;
}
const RenderOptions& Renderer::options() const { return impl_->options; }
const cad::TriangleMesh& Renderer::mesh() const { return *impl_->mesh; }

namespace {

// Rasterises one camera-frame triangle (all z >= near) with id `id` into the buffers:
// pixel centres at integer canvas coordinates, both orientations, z test on 1/z.
void RasteriseTriangle(const Vec3& a, const Vec3& b, const Vec3& c, std::int32_t id,
                       const CanvasSetup& cs, Buffers* buf) {
  const double X[3] = {cs.fx * a.x() / a.z() + cs.cx, cs.fx * b.x() / b.z() + cs.cx,
                       cs.fx * c.x() / c.z() + cs.cx};
  const double Y[3] = {cs.fy * a.y() / a.z() + cs.cy, cs.fy * b.y() / b.z() + cs.cy,
                       cs.fy * c.y() / c.z() + cs.cy};
  const double W[3] = {1.0 / a.z(), 1.0 / b.z(), 1.0 / c.z()};
  const double area = (X[1] - X[0]) * (Y[2] - Y[0]) - (X[2] - X[0]) * (Y[1] - Y[0]);
  if (!(std::abs(area) > 1e-12)) return;
  const double xmin = std::min({X[0], X[1], X[2]}), xmax = std::max({X[0], X[1], X[2]});
  const double ymin = std::min({Y[0], Y[1], Y[2]}), ymax = std::max({Y[0], Y[1], Y[2]});
  if (xmax < 0 || ymax < 0 || xmin > buf->width - 1 || ymin > buf->height - 1) return;
  // Sample rows y have sample y positions within y +- 0.5 (the jitter).
  const int y0 = std::max(0, static_cast<int>(std::ceil(ymin - 0.5)));
  const int y1 = std::min(buf->height - 1, static_cast<int>(std::floor(ymax + 0.5)));
  const double sign = area > 0 ? 1.0 : -1.0;
  // Edge i from vertex i to i+1: E(x, y) = A x + B y + C >= 0 inside (after `sign`).
  double A[3], B[3], C[3];
  for (int i = 0; i < 3; ++i) {
    const int j = (i + 1) % 3;
    A[i] = -(Y[j] - Y[i]) * sign;
    B[i] = (X[j] - X[i]) * sign;
    C[i] = -(A[i] * X[i] + B[i] * Y[i]);
  }
  // 1/z is affine in canvas coordinates: w = wa x + wb y + wc.
  const double inv_area = 1.0 / area;
  const double wa = ((W[1] - W[0]) * (Y[2] - Y[0]) - (W[2] - W[0]) * (Y[1] - Y[0])) * inv_area;
  const double wb = ((X[1] - X[0]) * (W[2] - W[0]) - (X[2] - X[0]) * (W[1] - W[0])) * inv_area;
  const double wc = W[0] - wa * X[0] - wb * Y[0];
  const double eps = 1e-9;
  const int s = static_cast<int>(cs.jitter.size());
  for (int y = y0; y <= y1; ++y) {
    float* zrow = buf->inv_z.data() + static_cast<size_t>(y) * buf->width;
    std::int32_t* irow = buf->id.data() + static_cast<size_t>(y) * buf->width;
    const double jx = cs.jitter[y % s];
    // Samples x = r, r + s, ... of this row share the sample y position y + jitter[r].
    for (int r = 0; r < s; ++r) {
      const double ys = y + cs.jitter[r];
      // Span in sample x positions xs = x + jx.
      double lo = jx, hi = buf->width - 1.0 + jx;
      bool empty = false;
      for (int i = 0; i < 3; ++i) {
        const double rest = B[i] * ys + C[i];
        if (A[i] > 0) {
          lo = std::max(lo, -rest / A[i] - eps);
        } else if (A[i] < 0) {
          hi = std::min(hi, -rest / A[i] + eps);
        } else if (rest < -eps) {
          empty = true;
        }
      }
      if (empty || lo > hi) continue;
      int x0 = static_cast<int>(std::ceil(lo - jx));
      const int x1 = static_cast<int>(std::floor(hi - jx));
      x0 = std::max(0, x0);
      x0 += ((r - x0) % s + s) % s;  // first x >= x0 with x % s == r
      const double wrow = wb * ys + wc + wa * jx;
      for (int x = x0; x <= x1; x += s) {
        const float w = static_cast<float>(wa * x + wrow);
        if (w > zrow[x]) {
          zrow[x] = w;
          irow[x] = id;
        }
      }
    }
  }
}

// Clips the camera-frame triangle against z >= near and rasterises the pieces.
void ClipAndRasterise(const Vec3 (&v)[3], double near, std::int32_t id, const CanvasSetup& cs,
                      Buffers* buf) {
  const bool in[3] = {v[0].z() >= near, v[1].z() >= near, v[2].z() >= near};
  const int n_in = in[0] + in[1] + in[2];
  if (n_in == 0) return;
  if (n_in == 3) {
    RasteriseTriangle(v[0], v[1], v[2], id, cs, buf);
    return;
  }
  // Sutherland-Hodgman against one plane: at most 4 vertices.
  Vec3 poly[4];
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const Vec3& p = v[i];
    const Vec3& q = v[(i + 1) % 3];
    const bool pin = in[i], qin = in[(i + 1) % 3];
    if (pin) poly[n++] = p;
    if (pin != qin) {
      const double t = (near - p.z()) / (q.z() - p.z());
      Vec3 r = p + t * (q - p);
      r.z() = near;
      poly[n++] = r;
    }
  }
  for (int i = 1; i + 1 < n; ++i) RasteriseTriangle(poly[0], poly[i], poly[i + 1], id, cs, buf);
}

}  // namespace

namespace {

// Step 1, the targets: target k gets the ids ntri + 2k and ntri + 2k + 1 (two triangles).
void RasteriseTargets(const std::vector<PlanarTarget>& targets, const Pose3& cam_T_world,
                      std::int32_t ntri, double near, const CanvasSetup& cs, Buffers* buf) {
  for (size_t k = 0; k < targets.size(); ++k) {
    Vec2 lo, hi;
    targets[k].Extent(&lo, &hi);
    const Pose3 cam_T_target = cam_T_world * targets[k].world_T_target;
    const Vec3 c00 = cam_T_target * Vec3(lo.x(), lo.y(), 0),
               c10 = cam_T_target * Vec3(hi.x(), lo.y(), 0);
    const Vec3 c11 = cam_T_target * Vec3(hi.x(), hi.y(), 0),
               c01 = cam_T_target * Vec3(lo.x(), hi.y(), 0);
    const Vec3 t0[3] = {c00, c10, c11}, t1[3] = {c00, c11, c01};
    ClipAndRasterise(t0, near, ntri + 2 * static_cast<std::int32_t>(k), cs, buf);
    ClipAndRasterise(t1, near, ntri + 2 * static_cast<std::int32_t>(k) + 1, cs, buf);
  }
}

// Step 2, per target: its pose, plane and fill term in the camera frame.
std::vector<TargetShade> ShadeTargets(const std::vector<PlanarTarget>& targets,
                                      const Pose3& cam_T_world, const RenderOptions& o) {
  std::vector<TargetShade> tshade(targets.size());
  for (size_t k = 0; k < targets.size(); ++k) {
    const Pose3 cam_T_target = cam_T_world * targets[k].world_T_target;
    tshade[k].target_T_cam = cam_T_target.inverse();
    tshade[k].n_cam = cam_T_target.linear().col(2);
    tshade[k].d = tshade[k].n_cam.dot(cam_T_target.translation());
    Vec3 n_world = -targets[k].world_T_target.linear().col(2);  // printed side faces -z
    tshade[k].fill = o.fill * (0.5 + 0.5 * std::abs(n_world.dot(o.fill_direction_world)));
  }
  return tshade;
}

// Step 2, one sample of a planar target at canvas (x, y) with sample residue `residue`:
// exact ray-plane intersection (double), then the texture.
float ShadeTargetSample(int x, int y, int residue, const CanvasSetup& cs, const TargetShade& ts,
                        const PlanarTarget& target, const RenderOptions& o) {
  const int s_count = static_cast<int>(cs.jitter.size());
  const double inv_fx = 1.0 / cs.fx, inv_fy = 1.0 / cs.fy;
  const double rx = (x + cs.jitter[y % s_count] - cs.cx) * inv_fx;
  const double ry = (y + cs.jitter[residue] - cs.cy) * inv_fy;
  const double ray_norm = std::sqrt(rx * rx + ry * ry + 1.0);
  const Vec3 ray(rx, ry, 1.0);
  const double denom = ts.n_cam.dot(ray);
  if (std::abs(denom) < 1e-12) return static_cast<float>(o.background);
  const double s = ts.d / denom;
  const Vec3 p_t = ts.target_T_cam * (s * ray);
  double albedo = target.AlbedoAt(p_t.x(), p_t.y(), o);
  if (albedo < 0) albedo = o.target_white;  // rounding at the plate's rim
  const double cos_v = std::min(1.0, std::abs(denom) / ray_norm);
  const double dist = s * ray_norm;
  const double d_ref = o.lamp_reference_distance_m;
  const double att = d_ref > 0 ? 2.0 / (1.0 + (dist / d_ref) * (dist / d_ref)) : 1.0;
  return static_cast<float>(albedo * (o.ambient + o.lamp * att * cos_v + ts.fill));
}

// Step 3: pixel-area integration (box filter over the s x s samples) and the true lens
// distortion (remap to output pixels), scratch->canvas into scratch->image.
void IntegrateAndDistort(const CanvasSetup& cs, const RenderOptions& o, Scratch* scratch) {
  cv::Mat& boxed = scratch->boxed;
  const int s = cs.supersample;
  if (s > 1) {
    cv::blur(scratch->canvas, boxed, cv::Size(s, s), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  } else {
    boxed = scratch->canvas;
  }
  cv::remap(boxed, scratch->image, cs.map_x, cs.map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(o.background));
}

// Step 4: optical blur, sensor noise (Box-Muller pairs drawn from `rng` in raster order; none
// when rng is null) and quantisation to 8 bits.
Image BlurNoiseQuantise(const CameraIntrinsics& camera, const RenderOptions& o, Rng* rng,
                        cv::Mat* image) {
  if (o.blur_sigma_px > 0) {
    cv::GaussianBlur(*image, *image, cv::Size(0, 0), o.blur_sigma_px, o.blur_sigma_px,
                     cv::BORDER_REPLICATE);
  }
  Image result(camera.width, camera.height, 1);
  const bool noisy = rng != nullptr && o.image_noise_sigma > 0;
  const double sigma = o.image_noise_sigma;
  bool have_spare = false;
  double spare = 0.0;
  constexpr double kTwoPi = 6.283185307179586476925;
  for (int y = 0; y < camera.height; ++y) {
    const float* in = image->ptr<float>(y);
    std::uint8_t* out = result.pixels.data() + static_cast<size_t>(y) * camera.width;
    for (int x = 0; x < camera.width; ++x) {
      double v = in[x];
      if (noisy) {
        // Box-Muller pairs on raw engine output: bit-reproducible wherever Rng is.
        double g;
        if (have_spare) {
          g = spare;
          have_spare = false;
        } else {
          const double u1 =
              (static_cast<double>((*rng)() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
          const double u2 =
              (static_cast<double>((*rng)() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
          const double r = std::sqrt(-2.0 * std::log(u1));
          g = r * std::cos(kTwoPi * u2);
          spare = r * std::sin(kTwoPi * u2);
          have_spare = true;
        }
        v += sigma * g;
      }
      out[x] = static_cast<std::uint8_t>(std::clamp(std::floor(v + 0.5), 0.0, 255.0));
    }
  }
  return result;
}

}  // namespace

void Renderer::Impl::RasteriseMesh(const Pose3& world_T_cam, const CanvasSetup& cs,
                                   Scratch* scratch, Buffers* buf) const {
  const RenderOptions& o = options;
  const auto ntri = static_cast<std::int32_t>(mesh->num_triangles());
  const Pose3 cam_T_world = world_T_cam.inverse();
  const Mat3 R = cam_T_world.linear();
  const Vec3 t = cam_T_world.translation();
  std::vector<Vec3>& vcam = scratch->vcam;
  vcam.resize(mesh->num_vertices());
  for (size_t i = 0; i < mesh->num_vertices(); ++i) vcam[i] = R * mesh->vertices[i] + t;
  // Closed components the camera is outside of (their back faces are hidden).
  std::vector<char> cull_component(component_box.size());
  for (size_t c = 0; c < cull_component.size(); ++c) {
    Eigen::AlignedBox3d box = component_box[c];
    box.min().array() -= o.near_m;
    box.max().array() += o.near_m;
    cull_component[c] = !box.contains(world_T_cam.translation());
  }
  // Front to back (nearest vertex first, ties by index: deterministic), so that most
  // hidden samples fail the depth test instead of being written and overwritten.
  std::vector<std::pair<double, std::int32_t>>& order = scratch->order;
  order.clear();
  for (std::int32_t f = 0; f < ntri; ++f) {
    const auto& tri = mesh->triangles[f];
    const double zmax = std::max({vcam[tri[0]].z(), vcam[tri[1]].z(), vcam[tri[2]].z()});
    if (zmax < o.near_m) continue;  // wholly behind the near plane
    // Back faces of closed solids are hidden by their front faces (the camera is at the
    // origin: the face is seen from behind when n_out . v0 > 0, n_out the outward normal).
    const std::int32_t comp = component[f];
    if (comp >= 0 && cull_component[comp] &&
        component_orientation[comp] * (R * normals_world[f]).dot(vcam[tri[0]]) > 0) {
      continue;
    }
    const double zmin = std::min({vcam[tri[0]].z(), vcam[tri[1]].z(), vcam[tri[2]].z()});
    order.emplace_back(zmin, f);
  }
  std::sort(order.begin(), order.end());
  for (const auto& [zmin, f] : order) {
    const auto& tri = mesh->triangles[f];
    const Vec3 v[3] = {vcam[tri[0]], vcam[tri[1]], vcam[tri[2]]};
    ClipAndRasterise(v, o.near_m, f, cs, buf);
  }
}

FaceShading Renderer::Impl::ShadeFaces(const Mat3& cam_R_world,
                                       const std::vector<Vec3>& vcam) const {
  const auto ntri = static_cast<std::int32_t>(mesh->num_triangles());
  FaceShading faces;
  faces.n_cam.resize(ntri);
  faces.base.resize(ntri);
  for (std::int32_t f = 0; f < ntri; ++f) {
    Vec3 n = normals_world[f];
    const Vec3 nc = cam_R_world * n;
    // The camera is at the origin: the face looks at it when n . (0 - v) > 0.
    if (nc.dot(vcam[mesh->triangles[f][0]]) > 0) n = -n;
    faces.n_cam[f] = (cam_R_world * n).cast<float>();
    const float fill_term =
        static_cast<float>(options.fill * (0.5 + 0.5 * n.dot(options.fill_direction_world)));
    faces.base[f] = static_cast<float>(options.albedo * (options.ambient + fill_term));
  }
  return faces;
}

void Renderer::Impl::ShadeCanvas(const Pose3& cam_T_world, const CanvasSetup& cs,
                                 const std::vector<PlanarTarget>& targets, const Buffers& buf,
                                 Scratch* scratch) const {
  const RenderOptions& o = options;
  const auto ntri = static_cast<std::int32_t>(mesh->num_triangles());
  const FaceShading faces = ShadeFaces(cam_T_world.linear(), scratch->vcam);
  const std::vector<TargetShade> tshade = ShadeTargets(targets, cam_T_world, o);
  const double d_ref = o.lamp_reference_distance_m;
  const float bg = static_cast<float>(o.background);
  cv::Mat& canvas = scratch->canvas;
  canvas.create(cs.height, cs.width, CV_32F);
  const float* spec_table = specular_table.data();
  const double inv_fx = 1.0 / cs.fx, inv_fy = 1.0 / cs.fy;
  // Per-column ray x (the ray through canvas pixel (x, y) is (rx[x], ry, 1)).
  std::vector<float> rx_of(cs.width);
  for (int x = 0; x < cs.width; ++x) rx_of[x] = static_cast<float>((x - cs.cx) * inv_fx);
  const float lamp_a = static_cast<float>(o.albedo * o.lamp);
  const float spec = static_cast<float>(o.specular);
  // Attenuation 2 / (1 + (d / d_ref)^2) with d = |ray| / w: = 2 w^2 d_ref^2 / (w^2 d_ref^2 +
  // |ray|^2).
  const float dref2 = static_cast<float>(d_ref * d_ref);
  const bool falloff = d_ref > 0;
  for (int y = 0; y < cs.height; ++y) {
    float* out = canvas.ptr<float>(y);
    const std::int32_t* ids = buf.id.data() + static_cast<size_t>(y) * cs.width;
    const float* wz = buf.inv_z.data() + static_cast<size_t>(y) * cs.width;
    // Sample positions (x + jitter[y % s], y + jitter[x % s]), see CanvasSetup.
    const int s_count = static_cast<int>(cs.jitter.size());
    const float rx_shift = static_cast<float>(cs.jitter[y % s_count] * inv_fx);
    float ry_of[8];
    for (int r = 0; r < s_count; ++r) {
      ry_of[r] = static_cast<float>((y + cs.jitter[r] - cs.cy) * inv_fy);
    }
    int residue = -1;
    for (int x = 0; x < cs.width; ++x) {
      if (++residue == s_count) residue = 0;
      const std::int32_t id = ids[x];
      if (id < 0) {
        out[x] = bg;
        continue;
      }
      if (id >= ntri) {
        const int k = (id - ntri) / 2;
        out[x] = ShadeTargetSample(x, y, residue, cs, tshade[k], targets[k], o);
        continue;
      }
      // Metal: v = -ray / |ray| points to the camera, n faces the camera.
      const float ryf = ry_of[residue];
      const float rx = rx_of[x] + rx_shift;
      const float r2 = rx * rx + ryf * ryf + 1.0f;
      const Eigen::Vector3f& n = faces.n_cam[id];
      const float c = std::min(1.0f, std::abs(n.x() * rx + n.y() * ryf + n.z()) / std::sqrt(r2));
      float att = 1.0f;
      if (falloff) {
        const float w2 = wz[x] * wz[x] * dref2;
        att = 2.0f * w2 / (w2 + r2);
      }
      const float fi = c * kSpecularSteps;
      const int i = static_cast<int>(fi);
      const float highlight = spec_table[i] + (fi - i) * (spec_table[i + 1] - spec_table[i]);
      out[x] = faces.base[id] + att * (lamp_a * c + spec * highlight);
    }
  }
}

// The four steps: rasterise (mesh, then targets), shade, integrate and distort, then blur,
// noise and quantise.
Image Renderer::Render(const CameraIntrinsics& camera, const Pose3& world_T_cam, Rng* rng,
                       const std::vector<PlanarTarget>& targets) const {
  camera.Validate("Renderer camera");
  VERGE_THROW_IF(!AllFinite(world_T_cam.matrix()), "Renderer: camera pose is not finite");
  for (size_t k = 0; k < targets.size(); ++k) targets[k].Validate("target " + std::to_string(k));
  const RenderOptions& o = impl_->options;
  const std::shared_ptr<const CanvasSetup> cs_ptr = impl_->Canvas(camera);
  const CanvasSetup& cs = *cs_ptr;
  const auto ntri = static_cast<std::int32_t>(impl_->mesh->num_triangles());

  // 1. Rasterise: mesh triangles get ids 0..ntri-1, target k the ids ntri + 2k, +1.
  std::unique_ptr<Scratch> scratch = impl_->AcquireScratch();
  Buffers buf{cs.width, cs.height, scratch->inv_z, scratch->id};
  buf.inv_z.assign(static_cast<size_t>(cs.width) * cs.height, 0.0f);
  buf.id.assign(buf.inv_z.size(), -1);
  impl_->RasteriseMesh(world_T_cam, cs, scratch.get(), &buf);
  const Pose3 cam_T_world = world_T_cam.inverse();
  RasteriseTargets(targets, cam_T_world, ntri, o.near_m, cs, &buf);
  // 2. Shade.
  impl_->ShadeCanvas(cam_T_world, cs, targets, buf, scratch.get());
  // 3. Pixel-area integration and the true lens distortion.
  IntegrateAndDistort(cs, o, scratch.get());
  // 4. Optical blur, sensor noise, quantisation.
  Image result = BlurNoiseQuantise(camera, o, rng, &scratch->image);
  impl_->ReleaseScratch(std::move(scratch));
  return result;
}

}  // namespace verge::simulation
