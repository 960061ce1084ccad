// verge view MODEL --camera CAMERA.yaml --pose POSE [--look-at X,Y,Z] [--json]
//                  [--image OUT.png]
// The junctions and lines a camera at world_T_cam should see, and a picture of the
// predicted wireframe (visible line pieces) with the visible junctions marked.
//
// POSE is world_T_cam in verge::ParsePose syntax ("x,y,z,roll,pitch,yaw" in m and deg,
// R = Rz(yaw) Ry(pitch) Rx(roll), or "x,y,z,qx,qy,qz,qw"). The camera's optical frame is
// z forward, x right, y down, so roll = -90, pitch = 0, yaw = psi - 90 looks horizontally
// along the world heading psi (yaw -90 looks along +x, yaw 0 along +y) with the image's
// up along world +z. --look-at replaces the rotation by one looking from the pose's
// position at the given world point, image up along world +z.
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/camera.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

namespace {

Vec3 ParsePoint(const std::string& text, const std::string& what) {
  std::string s = text;
  for (char& c : s) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(s);
  Vec3 p;
  std::string rest;
  VERGE_THROW_IF(!(in >> p.x() >> p.y() >> p.z()) || (in >> rest) || !AllFinite(p),
                 what << ": expected three numbers x,y,z, got \"" << text << "\"");
  return p;
}

nlohmann::json Json2(const Vec2& v) { return nlohmann::json::array({v.x(), v.y()}); }

}  // namespace

CommandJob SetupView(CLI::App& sub) {
  struct Args {
    std::string model, camera, pose, look_at, image;
    ModelImportArgs import;  // --unit, --up-axis
    bool json = false;
    bool quiet = false;
    cad::ViewOptions view;
  };
  auto args = std::make_shared<Args>();
  sub.add_option("MODEL", args->model, "CAD file")->required();
  sub.add_option("--camera", args->camera,
                 "Camera intrinsics, OpenCV FileStorage YAML (camera_matrix, "
                 "distortion_coefficients, image_width, image_height)")
      ->required();
  sub.add_option("--pose", args->pose,
                 "world_T_cam: x,y,z,roll,pitch,yaw (m, deg) or x,y,z,qx,qy,qz,qw; camera "
                 "frame z forward, x right, y down (roll=-90,pitch=0,yaw=-90 looks along +x)")
      ->required();
  sub.add_option("--look-at", args->look_at,
                 "x,y,z: look from the pose's position at this world point (image up = +z)");
  AddModelImportOptions(sub, &args->import);
  sub.add_option("--window", args->view.window_half_size_px,
                 "Half side of the window around each junction for the line count (px)")
      ->capture_default_str();
  sub.add_option("--min-segment", args->view.min_segment_px,
                 "Shortest visible line piece that counts (px)")
      ->capture_default_str();
  AddJsonFlag(sub, &args->json, "the view (camera, junctions with branches, line segments)");
  AddQuietFlag(sub, &args->quiet);
  sub.add_option("--image", args->image,
                 "Write the predicted wireframe with the junctions marked (PNG)");
  return [args]() -> int {
    const cad::ImportOptions import_options = args->import.ImportOptions();
    const cad::Model model = cad::Model::Load(args->model, import_options);
    const CameraIntrinsics camera = ReadCameraYaml(args->camera);
    Pose3 world_T_cam = ParsePose(args->pose, "--pose");
    if (!args->look_at.empty()) {
      world_T_cam =
          CameraLookingAt(world_T_cam.translation(), ParsePoint(args->look_at, "--look-at"));
    }
    const cad::ViewResult view = model.View(camera, world_T_cam, args->view);

    if (args->json) {
      nlohmann::json out;
      out["model"] = args->model;
      out["world_T_cam"] = FormatPose(world_T_cam);
      out["lines_in_image"] = view.lines_in_image;
      nlohmann::json junctions = nlohmann::json::array();
      for (const cad::VisibleJunction& j : view.junctions) {
        nlohmann::json branches = nlohmann::json::array();
        for (size_t b = 0; b < j.branch_line_ids.size(); ++b) {
          branches.push_back({{"line_id", j.branch_line_ids[b]},
                              {"direction_px", Json2(j.branch_directions_px[b])},
                              {"length_px", j.branch_lengths_px[b]}});
        }
        const Vec3 p = model.junctions()[j.junction_id].position;
        junctions.push_back({{"id", j.junction_id},
                             {"position", {p.x(), p.y(), p.z()}},
                             {"pixel", Json2(j.pixel)},
                             {"depth_m", j.depth_m},
                             {"lines_in_window", j.lines_in_window},
                             {"branches", branches}});
      }
      nlohmann::json segments = nlohmann::json::array();
      for (const cad::ImageSegment& s : view.segments) {
        segments.push_back({{"line_id", s.line_id}, {"a", Json2(s.a)}, {"b", Json2(s.b)}});
      }
      out["junctions"] = std::move(junctions);
      out["segments"] = std::move(segments);
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      std::printf("world_T_cam: %s\n", FormatPose(world_T_cam).c_str());
      std::printf("lines in image: %d (visible pieces: %zu)\n", view.lines_in_image,
                  view.segments.size());
      std::printf("visible junctions: %zu\n", view.junctions.size());
      std::printf("%6s %9s %9s %8s %7s %9s  %s\n", "id", "u_px", "v_px", "depth_m", "window",
                  "branches", "position_m");
      for (const cad::VisibleJunction& j : view.junctions) {
        const Vec3 p = model.junctions()[j.junction_id].position;
        std::printf("%6d %9.2f %9.2f %8.3f %7d %9zu  %.4f %.4f %.4f\n", j.junction_id, j.pixel.x(),
                    j.pixel.y(), j.depth_m, j.lines_in_window, j.branch_line_ids.size(), p.x(),
                    p.y(), p.z());
      }
    }
    if (!args->image.empty()) {
      cv::Mat img(camera.height, camera.width, CV_8UC3, cv::Scalar(24, 24, 24));
      const int shift = 4;  // sub-pixel drawing
      auto pt = [](const Vec2& p) {
        return cv::Point(static_cast<int>(std::lround(p.x() * 16)),
                         static_cast<int>(std::lround(p.y() * 16)));
      };
      for (const cad::ImageSegment& s : view.segments) {
        cv::line(img, pt(s.a), pt(s.b), cv::Scalar(230, 230, 230), 1, cv::LINE_AA, shift);
      }
      for (const cad::VisibleJunction& j : view.junctions) {
        cv::circle(img, pt(j.pixel), 4 * 16, cv::Scalar(0, 0, 255), 1, cv::LINE_AA, shift);
        for (size_t b = 0; b < j.branch_directions_px.size(); ++b) {
          const Vec2 tip = j.pixel + 12.0 * j.branch_directions_px[b];
          cv::line(img, pt(j.pixel), pt(tip), cv::Scalar(0, 200, 255), 1, cv::LINE_AA, shift);
        }
      }
      VERGE_THROW_IF(!cv::imwrite(args->image, img), args->image << ": cannot write the image");
      if (!args->quiet) std::fprintf(stderr, "verge view: wrote %s\n", args->image.c_str());
    }
    return 0;
  };
}

}  // namespace verge::cli
