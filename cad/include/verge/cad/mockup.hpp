// Parametric generator of a ship double-hull cell, the kind of structure the paper's
// mockup (3 m x 4 m x 2.5 m) stands for and the legged robot walks in.
//
// World frame of the generated model (metres):
//   origin  at the centre of the floor's inner (top) surface,
//   x       along the short side (length_x_m, default 3 m): inner faces of the two long
//           walls at x = -length_x_m/2 and x = +length_x_m/2,
//   y       along the long side (width_y_m, default 4 m): inner faces of the two short
//           walls at y = -width_y_m/2 (with the manhole) and y = +width_y_m/2 (cut-out),
//   z       up: floor inner face at z = 0, ceiling inner face at z = height_z_m (2.5 m).
// The inner dimensions are length x width x height; the plates (plate_thickness_m) lie
// outside them. Every part is a closed solid with outward normals, so a camera inside the
// cell sees the inner faces of the plates. Parts touch (stiffeners stand on the plates,
// the floor and ceiling fit between the walls) but never interpenetrate, so every visible
// crease is an edge of some part.
//
// Parts:
//  * floor, ceiling, four walls: plates of plate_thickness_m;
//  * wall y = -W/2 has a rectangular manhole, wall y = +W/2 a rectangular cut-out;
//  * vertical stiffeners on every wall at regular spacing, alternating flat bars and
//    L profiles (web + flange), from floor to ceiling;
//  * horizontal intercostal stringers (flat-bar pieces between the vertical stiffeners),
//    two levels on the long walls, one on the short walls;
//  * triangular knee brackets at the feet of the long-wall flat bars;
//  * transverse flat-bar stiffeners under the ceiling, and a ceiling girder (T: web and
//    flange) across the cell at y = 0 with a rectangular lightening hole in its web.
#pragma once

#include <string>
#include <vector>

#include "verge/cad/mesh.hpp"

namespace verge::cad {

struct MockupOptions {
  double length_x_m = 3.0;  // inner size along x
  double width_y_m = 4.0;   // inner size along y
  double height_z_m = 2.5;  // inner size along z
  double plate_thickness_m = 0.010;

  // Vertical wall stiffeners: spacing along each wall, first one half a spacing from the
  // corner (so that none sits in a corner). Flat bars and L profiles alternate.
  double long_wall_stiffener_spacing_m = 0.5;
  double short_wall_stiffener_spacing_m = 0.6;
  double stiffener_depth_m = 0.100;      // web height from the plate
  double stiffener_thickness_m = 0.010;  // web thickness
  double flange_width_m = 0.050;         // L profile flange (one side of the web)
  double flange_thickness_m = 0.010;

  // Horizontal intercostal stringers (pieces between the stiffeners): on the long walls at
  // each of stringer_heights_m, on the short walls at short_wall_stringer_height_m
  // (between the manhole and the cut-out). Heights of their centres above the floor.
  std::vector<double> stringer_heights_m = {0.6, 1.2, 1.8};
  double short_wall_stringer_height_m = 1.55;
  double stringer_depth_m = 0.080;
  bool stringers = true;
  // Triangular knee brackets at the feet of the long-wall flat bars (legs of this size,
  // 0 = none): diagonal lines for junctions in other directions.
  double bracket_size_m = 0.15;

  // Ceiling: transverse flat bars along x every ceiling_stiffener_spacing_m (skipping
  // the girder position y = 0), and a T girder along x at y = 0.
  double ceiling_stiffener_spacing_m = 0.5;
  double ceiling_stiffener_depth_m = 0.080;
  double girder_depth_m = 0.300;
  double girder_thickness_m = 0.012;
  double girder_flange_width_m = 0.120;
  double girder_hole_width_m = 0.500;  // lightening hole, centred in the web
  double girder_hole_height_m = 0.120;

  // Manhole in wall y = -W/2 (centred in x, bottom at manhole_sill_m) and cut-out in
  // wall y = +W/2 (centred in x, top at cutout_top_m below the ceiling).
  double manhole_width_m = 0.60;
  double manhole_height_m = 0.80;
  double manhole_sill_m = 0.40;
  double cutout_width_m = 0.40;
  double cutout_height_m = 0.30;
  double cutout_top_gap_m = 0.30;

  // Throws verge::Error naming the field when a size is not positive or parts would not
  // fit (openings outside their walls, stringer above the ceiling, ...).
  void Validate() const;
};

// The cell as one triangle mesh (a few thousand triangles with the defaults).
TriangleMesh MakeMockup(const MockupOptions& options = {});

// OBJ header comment lines ("# ...\n") describing the parameters and the frame.
std::string MockupObjHeader(const MockupOptions& options);

}  // namespace verge::cad
