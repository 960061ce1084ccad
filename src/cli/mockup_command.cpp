// verge mockup --out FILE [options]: writes the parametric double-hull cell (OBJ, metres).
// With the default options it reproduces datasets/mockup/mockup.obj.
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "verge/cad/mockup.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"

namespace verge::cli {

CommandJob SetupMockup(CLI::App& sub) {
  struct Args {
    std::string out;
    cad::MockupOptions options;
    bool no_stringers = false;
    bool json = false;
    bool quiet = false;
  };
  auto args = std::make_shared<Args>();
  cad::MockupOptions& o = args->options;
  sub.add_option("--out,-o", args->out, "Output OBJ file (metres)")->required();
  sub.add_option("--length", o.length_x_m, "Inner size along x (m)")->capture_default_str();
  sub.add_option("--width", o.width_y_m, "Inner size along y (m)")->capture_default_str();
  sub.add_option("--height", o.height_z_m, "Inner size along z (m)")->capture_default_str();
  sub.add_option("--plate-thickness", o.plate_thickness_m, "Plate thickness (m)")
      ->capture_default_str();
  sub.add_option("--long-wall-spacing", o.long_wall_stiffener_spacing_m,
                 "Stiffener spacing on the long walls x = +-length/2 (m)")
      ->capture_default_str();
  sub.add_option("--short-wall-spacing", o.short_wall_stiffener_spacing_m,
                 "Stiffener spacing on the short walls y = +-width/2 (m)")
      ->capture_default_str();
  sub.add_option("--ceiling-spacing", o.ceiling_stiffener_spacing_m,
                 "Spacing of the ceiling flat bars (m)")
      ->capture_default_str();
  sub.add_option("--stiffener-depth", o.stiffener_depth_m, "Stiffener web height (m)")
      ->capture_default_str();
  sub.add_option("--stiffener-thickness", o.stiffener_thickness_m, "Stiffener web thickness (m)")
      ->capture_default_str();
  sub.add_option("--stringer-heights", o.stringer_heights_m,
                 "Heights of the long-wall stringers above the floor (m)")
      ->capture_default_str();
  sub.add_option("--bracket-size", o.bracket_size_m,
                 "Leg of the knee brackets at the flat bars' feet (m, 0 = none)")
      ->capture_default_str();
  sub.add_flag("--no-stringers", args->no_stringers, "Leave out the long-wall stringers");
  sub.add_option("--girder-depth", o.girder_depth_m, "Ceiling girder web height (m)")
      ->capture_default_str();
  sub.add_option("--manhole-width", o.manhole_width_m, "Manhole width (m)")->capture_default_str();
  sub.add_option("--manhole-height", o.manhole_height_m, "Manhole height (m)")
      ->capture_default_str();
  AddJsonFlag(sub, &args->json, "the file written, its vertex and triangle counts and size");
  AddQuietFlag(sub, &args->quiet);
  return [args]() -> int {
    cad::MockupOptions options = args->options;
    if (args->no_stringers) options.stringers = false;
    const cad::TriangleMesh mesh = cad::MakeMockup(options);
    cad::WriteObj(args->out, mesh, cad::MockupObjHeader(options));
    if (args->json) {
      Json j;
      j["path"] = args->out;
      j["vertices"] = mesh.num_vertices();
      j["triangles"] = mesh.num_triangles();
      j["inner_size_m"] = {options.length_x_m, options.width_y_m, options.height_z_m};
      std::printf("%s\n", j.dump(2).c_str());
    }
    if (!args->quiet)
      std::fprintf(stderr, "verge mockup: wrote %s (%zu vertices, %zu triangles)\n",
                   args->out.c_str(), mesh.num_vertices(), mesh.num_triangles());
    return 0;
  };
}

}  // namespace verge::cli
