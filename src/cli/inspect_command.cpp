// verge inspect MODEL [--unit U] [--up-axis A] [--json]: counts, bounding box, feature
// lines and junctions of a CAD model, and the unit and up axis the file declares.
#include <cstdio>
#include <memory>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/cad/import.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::cli {

namespace {
nlohmann::json JsonVec(const Vec3& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }
}  // namespace

CommandJob SetupInspect(CLI::App& sub) {
  struct Args {
    std::string model;
    ModelImportArgs import;  // --unit, --up-axis
    bool json = false;
    bool quiet = false;
    double feature_angle_flag_deg = 30.0;
  };
  auto args = std::make_shared<Args>();
  sub.add_option("MODEL", args->model, "CAD file (OBJ, STL, PLY, OFF, glTF, GLB, ...)")->required();
  AddModelImportOptions(sub, &args->import);
  sub.add_option("--feature-angle", args->feature_angle_flag_deg,
                 "Dihedral angle above which an edge is a feature edge (deg)")
      ->capture_default_str();
  AddJsonFlag(sub, &args->json,
              "counts, bbox, junctions (id, position, line_ids) and lines (id, a, b)");
  AddQuietFlag(sub, &args->quiet);
  return [args]() -> int {
    const cad::ImportOptions import_options = args->import.ImportOptions();
    cad::ModelOptions model_options;
    model_options.feature_angle_rad = DegToRad(args->feature_angle_flag_deg);
    cad::ImportSummary summary;
    cad::TriangleMesh mesh = cad::ImportMesh(args->model, import_options, &summary);
    const cad::Model model = cad::Model::FromMesh(std::move(mesh), model_options, args->model);
    const char* rotated = summary.up_axis_applied == cad::UpAxis::kX   ? "x"
                          : summary.up_axis_applied == cad::UpAxis::kY ? "y"
                                                                       : "";
    const Vec3 lo = model.bbox_min(), hi = model.bbox_max();
    if (args->json) {
      nlohmann::json out;
      out["model"] = args->model;
      out["vertices"] = model.mesh().num_vertices();
      out["triangles"] = model.mesh().num_triangles();
      out["feature_lines"] = model.lines().size();
      out["num_junctions"] = model.junctions().size();
      out["bbox_min"] = JsonVec(lo);
      out["bbox_max"] = JsonVec(hi);
      out["metres_per_unit"] = summary.metres_per_unit;
      out["declared_metres_per_unit"] = summary.declared_metres_per_unit > 0
                                            ? nlohmann::json(summary.declared_metres_per_unit)
                                            : nlohmann::json(nullptr);
      out["declared_up_axis"] = summary.declared_up_axis.empty()
                                    ? nlohmann::json(nullptr)
                                    : nlohmann::json(summary.declared_up_axis);
      out["rotated_up_axis"] = *rotated ? nlohmann::json(rotated) : nlohmann::json(nullptr);
      nlohmann::json junctions = nlohmann::json::array();
      for (const cad::Junction& j : model.junctions()) {
        junctions.push_back({{"id", j.id},
                             {"position", JsonVec(j.position)},
                             {"line_ids", j.line_ids},
                             {"parts", j.parts}});
      }
      nlohmann::json lines = nlohmann::json::array();
      for (const cad::FeatureLine& l : model.lines()) {
        lines.push_back({{"id", l.id}, {"a", JsonVec(l.a)}, {"b", JsonVec(l.b)}});
      }
      nlohmann::json parts = nlohmann::json::array();
      for (const cad::ModelPart& p : model.parts()) {
        parts.push_back({{"id", p.id},
                         {"centroid", JsonVec(p.centroid)},
                         {"bbox_min", JsonVec(p.bbox_min)},
                         {"bbox_max", JsonVec(p.bbox_max)},
                         {"triangles", p.triangles}});
      }
      out["num_parts"] = model.parts().size();
      out["parts"] = std::move(parts);
      out["junctions"] = std::move(junctions);
      out["lines"] = std::move(lines);
      std::printf("%s\n", out.dump(2).c_str());
      return 0;
    }
    std::printf("model:         %s\n", args->model.c_str());
    std::printf("unit:          %.6g m per file unit (%s)\n", summary.metres_per_unit,
                import_options.unit                    ? "--unit"
                : summary.declared_metres_per_unit > 0 ? "declared by the file"
                                                       : "default");
    std::printf("up axis:       %s%s%s\n",
                summary.declared_up_axis.empty() ? "none declared"
                                                 : ("declared " + summary.declared_up_axis).c_str(),
                *rotated ? ", rotated onto +z: " : ", coordinates as written", rotated);
    std::printf("vertices:      %zu\n", model.mesh().num_vertices());
    std::printf("triangles:     %zu\n", model.mesh().num_triangles());
    std::printf("feature lines: %zu\n", model.lines().size());
    std::printf("junctions:     %zu\n", model.junctions().size());
    std::printf("parts:         %zu (connected pieces of the mesh)\n", model.parts().size());
    std::printf("bbox min:      %.6g %.6g %.6g m\n", lo.x(), lo.y(), lo.z());
    std::printf("bbox max:      %.6g %.6g %.6g m\n", hi.x(), hi.y(), hi.z());
    std::printf("size:          %.6g x %.6g x %.6g m\n", hi.x() - lo.x(), hi.y() - lo.y(),
                hi.z() - lo.z());
    return 0;
  };
}

}  // namespace verge::cli
