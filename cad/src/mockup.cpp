#include "verge/cad/mockup.hpp"

#include <cmath>
#include <map>
#include <sstream>
#include <tuple>
#include <vector>

#include "verge/common/error.hpp"

namespace verge::cad {
namespace {

// Builds a mesh out of quads, sharing vertices with identical coordinates, and orients
// every quad so that its normal points along a given outward direction.
class Builder {
 public:
  int Vertex(const Vec3& p) {
    const auto key = std::make_tuple(p.x(), p.y(), p.z());
    auto it = index_.find(key);
    if (it != index_.end()) return it->second;
    const int id = static_cast<int>(mesh_.vertices.size());
    mesh_.vertices.push_back(p);
    index_.emplace(key, id);
    return id;
  }
  // Convex planar quad p0 p1 p2 p3 (in order around it); `outward` picks the side.
  void Quad(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, const Vec3& outward) {
    const Vec3 n = (p1 - p0).cross(p2 - p0);
    int v[4] = {Vertex(p0), Vertex(p1), Vertex(p2), Vertex(p3)};
    if (n.dot(outward) < 0) std::swap(v[1], v[3]);
    mesh_.triangles.push_back({v[0], v[1], v[2]});
    mesh_.triangles.push_back({v[0], v[2], v[3]});
  }
  // Triangle p0 p1 p2 oriented along `outward`.
  void Tri(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& outward) {
    const Vec3 n = (p1 - p0).cross(p2 - p0);
    int v[3] = {Vertex(p0), Vertex(p1), Vertex(p2)};
    if (n.dot(outward) < 0) std::swap(v[1], v[2]);
    mesh_.triangles.push_back({v[0], v[1], v[2]});
  }
  // Triangular prism: triangle a b c extruded by e.
  void Prism(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& e) {
    const Vec3 centre = (a + b + c) / 3.0 + 0.5 * e;
    Tri(a, b, c, (a + b + c) / 3.0 - centre);
    Tri(a + e, b + e, c + e, (a + b + c) / 3.0 + e - centre);
    const Vec3 p[3] = {a, b, c};
    for (int i = 0; i < 3; ++i) {
      const Vec3& p0 = p[i];
      const Vec3& p1 = p[(i + 1) % 3];
      Quad(p0, p1, p1 + e, p0 + e, 0.5 * (p0 + p1) + 0.5 * e - centre);
    }
  }
  // Axis-aligned box.
  void Box(const Vec3& lo, const Vec3& hi) {
    for (int axis = 0; axis < 3; ++axis) {
      for (int side = 0; side < 2; ++side) Cap(lo, hi, axis, side);
    }
  }
  // Axis-aligned box [lo, hi] with a rectangular through-hole along `axis`; the hole spans
  // [hole_lo, hole_hi] in the two other coordinates (its `axis` coordinates are ignored).
  void HoledBox(const Vec3& lo, const Vec3& hi, int axis, const Vec3& hole_lo,
                const Vec3& hole_hi) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      const double w = side ? hi[axis] : lo[axis];
      Vec3 outward = Vec3::Zero();
      outward[axis] = side ? 1.0 : -1.0;
      const Vec3 o[4] = {At(axis, w, u, lo[u], v, lo[v]), At(axis, w, u, hi[u], v, lo[v]),
                         At(axis, w, u, hi[u], v, hi[v]), At(axis, w, u, lo[u], v, hi[v])};
      const Vec3 h[4] = {
          At(axis, w, u, hole_lo[u], v, hole_lo[v]), At(axis, w, u, hole_hi[u], v, hole_lo[v]),
          At(axis, w, u, hole_hi[u], v, hole_hi[v]), At(axis, w, u, hole_lo[u], v, hole_hi[v])};
      for (int i = 0; i < 4; ++i) Quad(o[i], o[(i + 1) % 4], h[(i + 1) % 4], h[i], outward);
    }
    HoledBoxSides(lo, hi, axis, hole_lo, hole_hi);
  }
  TriangleMesh Take() { return std::move(mesh_); }

 private:
  static Vec3 At(int a, double wa, int u, double wu, int v, double wv) {
    Vec3 p;
    p[a] = wa;
    p[u] = wu;
    p[v] = wv;
    return p;
  }
  // The cap of a plain box at lo[axis] (side 0) or hi[axis] (side 1).
  void Cap(const Vec3& lo, const Vec3& hi, int axis, int side) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    const double w = side ? hi[axis] : lo[axis];
    Vec3 outward = Vec3::Zero();
    outward[axis] = side ? 1.0 : -1.0;
    Quad(At(axis, w, u, lo[u], v, lo[v]), At(axis, w, u, hi[u], v, lo[v]),
         At(axis, w, u, hi[u], v, hi[v]), At(axis, w, u, lo[u], v, hi[v]), outward);
  }
  // The four outer sides of a box around `axis` and the four sides of its hole.
  void HoledBoxSides(const Vec3& lo, const Vec3& hi, int axis, const Vec3& hole_lo,
                     const Vec3& hole_hi) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    const double a0 = lo[axis], a1 = hi[axis];
    auto side_quads = [&](const Vec3& blo, const Vec3& bhi, double sign) {
      // Four faces of the rectangle [blo, bhi] in (u, v), extruded along axis; `sign` +1
      // for outward normals (outer sides), -1 for normals into the hole.
      const double cu = 0.5 * (blo[u] + bhi[u]), cv = 0.5 * (blo[v] + bhi[v]);
      const Vec3 c[4] = {At(axis, 0, u, blo[u], v, blo[v]), At(axis, 0, u, bhi[u], v, blo[v]),
                         At(axis, 0, u, bhi[u], v, bhi[v]), At(axis, 0, u, blo[u], v, bhi[v])};
      for (int i = 0; i < 4; ++i) {
        Vec3 p = c[i], q = c[(i + 1) % 4];
        Vec3 mid = 0.5 * (p + q);
        Vec3 outward = Vec3::Zero();
        outward[u] = mid[u] - cu;
        outward[v] = mid[v] - cv;
        outward *= sign;
        Vec3 p0 = p, p1 = q, p2 = q, p3 = p;
        p0[axis] = p1[axis] = a0;
        p2[axis] = p3[axis] = a1;
        Quad(p0, p1, p2, p3, outward);
      }
    };
    side_quads(lo, hi, 1.0);
    side_quads(hole_lo, hole_hi, -1.0);
  }

  TriangleMesh mesh_;
  std::map<std::tuple<double, double, double>, int> index_;
};

// Centres of stiffeners along [-half, half] at `spacing`, the first half a spacing from
// the end.
std::vector<double> Positions(double half, double spacing) {
  std::vector<double> out;
  const int n = static_cast<int>(std::floor(2.0 * half / spacing + 1e-9));
  const double first = -0.5 * (n - 1) * spacing;
  for (int k = 0; k < n; ++k) out.push_back(first + k * spacing);
  return out;
}

}  // namespace

void MockupOptions::Validate() const {
  auto positive = [](double v, const char* name) {
    VERGE_THROW_IF(!(v > 0) || !std::isfinite(v),
                   "mockup option " << name << " must be positive, got " << v);
  };
  positive(length_x_m, "length_x_m");
  positive(width_y_m, "width_y_m");
  positive(height_z_m, "height_z_m");
  positive(plate_thickness_m, "plate_thickness_m");
  positive(long_wall_stiffener_spacing_m, "long_wall_stiffener_spacing_m");
  positive(short_wall_stiffener_spacing_m, "short_wall_stiffener_spacing_m");
  positive(stiffener_depth_m, "stiffener_depth_m");
  positive(stiffener_thickness_m, "stiffener_thickness_m");
  positive(flange_width_m, "flange_width_m");
  positive(flange_thickness_m, "flange_thickness_m");
  positive(stringer_depth_m, "stringer_depth_m");
  positive(ceiling_stiffener_spacing_m, "ceiling_stiffener_spacing_m");
  positive(ceiling_stiffener_depth_m, "ceiling_stiffener_depth_m");
  positive(girder_depth_m, "girder_depth_m");
  positive(girder_thickness_m, "girder_thickness_m");
  positive(girder_flange_width_m, "girder_flange_width_m");
  positive(girder_hole_width_m, "girder_hole_width_m");
  positive(girder_hole_height_m, "girder_hole_height_m");
  positive(manhole_width_m, "manhole_width_m");
  positive(manhole_height_m, "manhole_height_m");
  positive(manhole_sill_m, "manhole_sill_m");
  positive(cutout_width_m, "cutout_width_m");
  positive(cutout_height_m, "cutout_height_m");
  positive(cutout_top_gap_m, "cutout_top_gap_m");
  const double min_side = std::min(length_x_m, width_y_m);
  VERGE_THROW_IF(stiffener_depth_m + flange_thickness_m >= 0.25 * min_side,
                 "mockup: stiffeners too deep for the cell");
  VERGE_THROW_IF(flange_width_m <= stiffener_thickness_m,
                 "mockup option flange_width_m must exceed stiffener_thickness_m");
  VERGE_THROW_IF(stringer_depth_m >= stiffener_depth_m,
                 "mockup option stringer_depth_m must be less than stiffener_depth_m");
  for (double h : stringer_heights_m) {
    VERGE_THROW_IF(!(h > stiffener_thickness_m + bracket_size_m) ||
                       !(h < height_z_m - girder_depth_m - flange_thickness_m),
                   "mockup option stringer_heights_m: " << h
                                                        << " does not lie between the brackets "
                                                           "and the girder");
  }
  VERGE_THROW_IF(
      !(short_wall_stringer_height_m > manhole_sill_m + manhole_height_m + 0.05) ||
          !(short_wall_stringer_height_m < height_z_m - cutout_top_gap_m - cutout_height_m - 0.05),
      "mockup option short_wall_stringer_height_m must lie between the manhole "
      "and the cut-out");
  VERGE_THROW_IF(!(bracket_size_m >= 0) || bracket_size_m > 0.5 * long_wall_stiffener_spacing_m,
                 "mockup option bracket_size_m must be in [0, half the long-wall spacing]");
  VERGE_THROW_IF(girder_depth_m + flange_thickness_m >= 0.5 * height_z_m,
                 "mockup option girder_depth_m is too large for height_z_m");
  VERGE_THROW_IF(
      girder_hole_height_m >= 0.8 * girder_depth_m || girder_hole_width_m >= 0.8 * length_x_m,
      "mockup: girder lightening hole does not fit its web");
  VERGE_THROW_IF(girder_flange_width_m <= girder_thickness_m,
                 "mockup option girder_flange_width_m must exceed girder_thickness_m");
  VERGE_THROW_IF(manhole_width_m >= length_x_m - 2 * short_wall_stiffener_spacing_m ||
                     manhole_sill_m + manhole_height_m >= height_z_m,
                 "mockup: the manhole does not fit its wall");
  VERGE_THROW_IF(cutout_width_m >= length_x_m - 2 * short_wall_stiffener_spacing_m ||
                     cutout_top_gap_m + cutout_height_m >= height_z_m,
                 "mockup: the cut-out does not fit its wall");
  VERGE_THROW_IF(ceiling_stiffener_spacing_m <= girder_flange_width_m,
                 "mockup option ceiling_stiffener_spacing_m must exceed girder_flange_width_m");
}

TriangleMesh MakeMockup(const MockupOptions& o) {
  o.Validate();
  Builder b;
  const double X = 0.5 * o.length_x_m, Y = 0.5 * o.width_y_m, H = o.height_z_m;
  const double t = o.plate_thickness_m, tw = o.stiffener_thickness_m, d = o.stiffener_depth_m;
  const double tf = o.flange_thickness_m, fw = o.flange_width_m;

  // Plates. The long walls (x = +-X) span the full outer size; floor, ceiling and the short
  // walls fit between them.
  b.Box({-X, -Y, -t}, {X, Y, 0});                   // floor
  b.Box({-X, -Y, H}, {X, Y, H + t});                // ceiling
  b.Box({X, -Y - t, -t}, {X + t, Y + t, H + t});    // long wall x = +X
  b.Box({-X - t, -Y - t, -t}, {-X, Y + t, H + t});  // long wall x = -X
  // Short wall y = -Y with the manhole, y = +Y with the cut-out (holes along y).
  const double mw = 0.5 * o.manhole_width_m;
  b.HoledBox({-X, -Y - t, -t}, {X, -Y, H + t}, 1, {-mw, 0, o.manhole_sill_m},
             {mw, 0, o.manhole_sill_m + o.manhole_height_m});
  const double cw = 0.5 * o.cutout_width_m;
  const double cut_top = H - o.cutout_top_gap_m;
  b.HoledBox({-X, Y, -t}, {X, Y + t, H + t}, 1, {-cw, 0, cut_top - o.cutout_height_m},
             {cw, 0, cut_top});

  // Long-wall stiffeners (vertical, along z), even index flat bar, odd index L profile
  // (flange at the web's tip, towards +y); stringer pieces between them.
  const std::vector<double> ys = Positions(Y, o.long_wall_stiffener_spacing_m);
  for (int side = -1; side <= 1; side += 2) {
    const double face = side * X;  // inner face of the wall
    auto span = [&](double depth0, double depth1) {
      // x range of the part from depth0 to depth1 off the wall, into the cell.
      const double x0 = face - side * depth0, x1 = face - side * depth1;
      return std::make_pair(std::min(x0, x1), std::max(x0, x1));
    };
    for (size_t k = 0; k < ys.size(); ++k) {
      const auto [wx0, wx1] = span(0, d);
      b.Box({wx0, ys[k] - 0.5 * tw, 0}, {wx1, ys[k] + 0.5 * tw, H});
      if (k % 2 == 1) {
        const auto [fx0, fx1] = span(d, d + tf);
        b.Box({fx0, ys[k] - 0.5 * tw, 0}, {fx1, ys[k] - 0.5 * tw + fw, H});
      }
    }
    for (double zs : o.stringers ? o.stringer_heights_m : std::vector<double>{}) {
      const auto [sx0, sx1] = span(0, o.stringer_depth_m);
      const double z0 = zs - 0.5 * tw, z1 = zs + 0.5 * tw;
      double y_prev = -Y;
      for (size_t k = 0; k <= ys.size(); ++k) {
        const double y_next = k < ys.size() ? ys[k] - 0.5 * tw : Y;
        b.Box({sx0, y_prev, z0}, {sx1, y_next, z1});
        if (k < ys.size()) y_prev = ys[k] + 0.5 * tw;
      }
    }
    // Knee brackets at the feet of the flat bars: triangles in the web's plane, against
    // the web's free edge, standing on the floor.
    if (o.bracket_size_m > 0) {
      for (size_t k = 0; k < ys.size(); k += 2) {
        const double x_tip = face - side * d;
        const Vec3 a(x_tip, ys[k] - 0.5 * tw, 0);
        const Vec3 bb(x_tip - side * o.bracket_size_m, ys[k] - 0.5 * tw, 0);
        const Vec3 c(x_tip, ys[k] - 0.5 * tw, o.bracket_size_m);
        b.Prism(a, bb, c, Vec3(0, tw, 0));
      }
    }
  }

  // Short-wall stiffeners (vertical), skipping positions that would cross the opening;
  // flange towards +x.
  const std::vector<double> xs = Positions(X, o.short_wall_stiffener_spacing_m);
  for (int side = -1; side <= 1; side += 2) {
    const double face = side * Y;
    const double half_opening = side < 0 ? mw : cw;
    auto span = [&](double depth0, double depth1) {
      const double y0 = face - side * depth0, y1 = face - side * depth1;
      return std::make_pair(std::min(y0, y1), std::max(y0, y1));
    };
    int index = 0;
    std::vector<double> kept;
    for (double x : xs) {
      if (std::abs(x) - 0.5 * tw - fw < half_opening + 0.05) continue;
      kept.push_back(x);
      const auto [wy0, wy1] = span(0, d);
      b.Box({x - 0.5 * tw, wy0, 0}, {x + 0.5 * tw, wy1, H});
      if (index++ % 2 == 1) {
        const auto [fy0, fy1] = span(d, d + tf);
        b.Box({x - 0.5 * tw, fy0, 0}, {x - 0.5 * tw + fw, fy1, H});
      }
    }
    if (o.stringers) {
      const auto [sy0, sy1] = span(0, o.stringer_depth_m);
      const double zs = o.short_wall_stringer_height_m;
      const double z0 = zs - 0.5 * tw, z1 = zs + 0.5 * tw;
      double x_prev = -X;
      for (size_t k = 0; k <= kept.size(); ++k) {
        const double x_next = k < kept.size() ? kept[k] - 0.5 * tw : X;
        b.Box({x_prev, sy0, z0}, {x_next, sy1, z1});
        if (k < kept.size()) x_prev = kept[k] + 0.5 * tw;
      }
    }
  }

  // Ceiling: transverse flat bars along x, and the T girder at y = 0 with a lightening
  // hole in its web.
  const std::vector<double> cys = Positions(Y, o.ceiling_stiffener_spacing_m);
  for (double y : cys) {
    if (std::abs(y) < 0.5 * o.girder_flange_width_m + tw) continue;
    b.Box({-X, y - 0.5 * tw, H - o.ceiling_stiffener_depth_m}, {X, y + 0.5 * tw, H});
  }
  const double gt = 0.5 * o.girder_thickness_m, gz = H - o.girder_depth_m;
  const double hz = gz + 0.5 * o.girder_depth_m, hw = 0.5 * o.girder_hole_width_m;
  b.HoledBox({-X, -gt, gz}, {X, gt, H}, 1, {-hw, 0, hz - 0.5 * o.girder_hole_height_m},
             {hw, 0, hz + 0.5 * o.girder_hole_height_m});
  const double gf = 0.5 * o.girder_flange_width_m;
  b.Box({-X, -gf, gz - tf}, {X, gf, gz});
  return b.Take();
}

std::string MockupObjHeader(const MockupOptions& o) {
  std::ostringstream s;
  s << "# verge mockup: a ship double-hull cell (generated by `verge mockup`, see\n"
    << "# datasets/README.md and cad/include/verge/cad/mockup.hpp). Metres.\n"
    << "# Frame: origin at the centre of the floor's inner surface, z up; inner faces of the\n"
    << "# walls at x = +-" << 0.5 * o.length_x_m << ", y = +-" << 0.5 * o.width_y_m
    << "; ceiling inner face at z = " << o.height_z_m << ".\n"
    << "# Manhole in wall y = -" << 0.5 * o.width_y_m << ", cut-out in wall y = +"
    << 0.5 * o.width_y_m << ".\n"
    << "# plate " << o.plate_thickness_m << ", stiffener spacing "
    << o.long_wall_stiffener_spacing_m << " / " << o.short_wall_stiffener_spacing_m
    << ", stiffener depth " << o.stiffener_depth_m << ", girder depth " << o.girder_depth_m
    << ", brackets " << o.bracket_size_m << "\n";
  return s.str();
}

}  // namespace verge::cad
