// verge junctions --image IMG --model MODEL --camera CAMERA.yaml --pose POSE [--json]
//                  [--overlay OUT.png] [--crops DIR] [--unit U] [--window H]
// Predicts the junctions a camera at world_T_cam (POSE, verge::ParsePose syntax) should see
// in the model (cad::Model::View) and looks for each in the image with the junction
// tracker (SUSAN + normalised Hough + matching, paper section III). Prints, for each
// predicted junction, the predicted and detected pixels or the status saying why not.
// The overlay draws each prediction as crossed lines along its predicted line directions
// (the paper's Fig. 4 "three crossed lines") in yellow, the detected lines through the
// detected junction in green, and the search window in grey. --crops writes, per junction,
// its window magnified 4x and contrast-stretched with the SUSAN edge pixels (red), every
// Hough line found (blue), the predicted directions (yellow) and the detection (green):
// the picture to look at when a junction is not found.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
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
#include "verge/common/geometry.hpp"
#include "verge/common/image.hpp"
#include "verge/measurement/junction_tracker.hpp"

namespace verge::cli {
namespace {

nlohmann::json Json2(const Vec2& v) { return nlohmann::json::array({v.x(), v.y()}); }
cv::Point2d Cv(const Vec2& v) { return {v.x(), v.y()}; }

// Anti-aliased line with sub-pixel end points (shift 4).
void Line(cv::Mat& img, const Vec2& a, const Vec2& b, const cv::Scalar& colour, int thickness) {
  constexpr int kShift = 4;
  auto p = [](const Vec2& v) {
    return cv::Point(static_cast<int>(std::lround(v.x() * 16)),
                     static_cast<int>(std::lround(v.y() * 16)));
  };
  cv::line(img, p(a), p(b), colour, thickness, cv::LINE_AA, kShift);
}

void WriteImage(const std::string& path, const cv::Mat& canvas) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, canvas);
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("cannot write image (") + e.msg + ")");
  }
  VERGE_THROW_IF(!ok, path << ": cannot write image");
}

// One junction's window, magnified, with what the tracker saw (see the file comment).
cv::Mat JunctionCrop(const Image& image, const cad::VisibleJunction& vj,
                     const measurement::JunctionDetection& d,
                     const measurement::SusanOptions& susan_options) {
  constexpr int kScale = 4;
  const measurement::PixelRect w = d.window;
  cv::Mat canvas(std::max(1, w.height) * kScale, std::max(1, w.width) * kScale, CV_8UC3,
                 cv::Scalar(0, 0, 0));
  if (w.empty()) return canvas;
  const cv::Mat grey(image.height, image.width, CV_8UC1,
                     const_cast<std::uint8_t*>(image.pixels.data()));
  cv::Mat roi = grey(cv::Rect(w.x, w.y, w.width, w.height)).clone(), stretched, big;
  cv::normalize(roi, stretched, 0, 255, cv::NORM_MINMAX);
  cv::resize(stretched, big, cv::Size(), kScale, kScale, cv::INTER_NEAREST);
  cv::cvtColor(big, canvas, cv::COLOR_GRAY2BGR);
  // Image pixel p (centre convention of susan.hpp) to canvas coordinates.
  auto to_canvas = [&](const Vec2& p) {
    return Vec2((p.x() - w.x + 0.5) * kScale, (p.y() - w.y + 0.5) * kScale);
  };
  measurement::SusanDetector susan(susan_options);
  for (const measurement::EdgePixel& e : susan.Detect(image, w)) {
    const Vec2 c = to_canvas(e.position);
    cv::circle(canvas, cv::Point(static_cast<int>(c.x()), static_cast<int>(c.y())), 1,
               cv::Scalar(40, 40, 230), -1);
  }
  for (const auto& l : d.lines) {
    Line(canvas, to_canvas(l.end_a), to_canvas(l.end_b), cv::Scalar(230, 120, 30), 2);
  }
  for (const Vec2& dir : vj.branch_directions_px) {
    Line(canvas, to_canvas(vj.pixel), to_canvas(vj.pixel + 20.0 * dir), cv::Scalar(0, 220, 255), 1);
  }
  if (d.found()) {
    const Vec2 c = to_canvas(d.pixel);
    cv::drawMarker(canvas, cv::Point(static_cast<int>(c.x()), static_cast<int>(c.y())),
                   cv::Scalar(60, 220, 60), cv::MARKER_CROSS, 24, 2);
  }
  cv::putText(
      canvas, std::to_string(vj.junction_id) + " " + measurement::JunctionStatusName(d.status),
      cv::Point(4, 14), cv::FONT_HERSHEY_PLAIN, 1.0, cv::Scalar(0, 220, 255), 1, cv::LINE_AA);
  return canvas;
}

struct JunctionsArgs {
  std::string image, model, camera, pose, overlay, crops;
  std::string unit = "m";
  bool json = false;
  bool quiet = false;
  int window = 48;
  double brightness_threshold = measurement::SusanOptions{}.brightness_threshold;
};

// The predicted junctions and what the tracker found for each (same order).
struct JunctionsResult {
  std::vector<cad::VisibleJunction> junctions;
  std::vector<measurement::JunctionDetection> detections;
  int found = 0;
};

void PrintJunctionsJson(const JunctionsArgs& args, const JunctionsResult& r) {
  nlohmann::json out;
  out["image"] = args.image;
  out["model"] = args.model;
  out["predicted"] = r.junctions.size();
  out["found"] = r.found;
  out["junctions"] = nlohmann::json::array();
  for (size_t i = 0; i < r.junctions.size(); ++i) {
    const auto& vj = r.junctions[i];
    const auto& d = r.detections[i];
    nlohmann::json j;
    j["junction_id"] = vj.junction_id;
    j["predicted_px"] = Json2(vj.pixel);
    j["depth_m"] = vj.depth_m;
    j["lines_in_window"] = vj.lines_in_window;
    j["status"] = measurement::JunctionStatusName(d.status);
    j["lines_found"] = d.lines.size();
    j["predicted_directions_px"] = nlohmann::json::array();
    for (const Vec2& dir : vj.branch_directions_px)
      j["predicted_directions_px"].push_back(Json2(dir));
    j["predicted_branch_lengths_px"] = vj.branch_lengths_px;
    j["predicted_branch_line_ids"] = vj.branch_line_ids;
    j["lines"] = nlohmann::json::array();
    for (const auto& l : d.lines) {
      j["lines"].push_back({{"end_a", Json2(l.end_a)},
                            {"end_b", Json2(l.end_b)},
                            {"support", l.support},
                            {"score", l.score},
                            {"rms_px", l.rms_px}});
    }
    if (d.found()) {
      j["detected_px"] = Json2(d.pixel);
      j["offset_px"] = (d.pixel - vj.pixel).norm();
      j["confidence"] = d.confidence;
      j["sigma_px"] = std::sqrt(d.covariance.trace());
      j["lines_used"] = d.matched_lines.size();
    } else {
      j["reason"] = d.reason;
    }
    out["junctions"].push_back(j);
  }
  std::printf("%s\n", out.dump(2).c_str());
}

void PrintJunctionsTable(const JunctionsResult& r) {
  std::printf("%d of %zu predicted junctions found\n", r.found, r.junctions.size());
  std::printf("%5s %18s %9s %18s %8s %6s %5s  %s\n", "id", "predicted_px", "lines_win",
              "detected_px", "offset", "conf", "lines", "status");
  for (size_t i = 0; i < r.junctions.size(); ++i) {
    const auto& vj = r.junctions[i];
    const auto& d = r.detections[i];
    const std::string pred = Format("(%.1f, %.1f)", vj.pixel.x(), vj.pixel.y());
    if (d.found()) {
      std::printf("%5d %18s %9d %18s %8.2f %6.2f %5zu  found\n", vj.junction_id, pred.c_str(),
                  vj.lines_in_window, Format("(%.2f, %.2f)", d.pixel.x(), d.pixel.y()).c_str(),
                  (d.pixel - vj.pixel).norm(), d.confidence, d.matched_lines.size());
    } else {
      std::printf("%5d %18s %9d %18s %8s %6s %5zu  %s: %s\n", vj.junction_id, pred.c_str(),
                  vj.lines_in_window, "-", "-", "-", d.lines.size(),
                  measurement::JunctionStatusName(d.status), d.reason.c_str());
    }
  }
}

// The image with each prediction, detection and search window (see the file comment).
void WriteOverlay(const Image& image, const JunctionsResult& r, const std::string& path) {
  const cv::Mat grey(image.height, image.width, CV_8UC1,
                     const_cast<std::uint8_t*>(image.pixels.data()));
  cv::Mat canvas;
  cv::cvtColor(grey, canvas, cv::COLOR_GRAY2BGR);
  const cv::Scalar yellow(0, 220, 255), green(60, 220, 60), grey_c(150, 150, 150), red(40, 40, 230);
  for (size_t i = 0; i < r.junctions.size(); ++i) {
    const auto& vj = r.junctions[i];
    const auto& d = r.detections[i];
    cv::rectangle(canvas, cv::Rect(d.window.x, d.window.y, d.window.width, d.window.height), grey_c,
                  1);
    for (const Vec2& dir : vj.branch_directions_px) {
      Line(canvas, vj.pixel - 14.0 * dir, vj.pixel + 14.0 * dir, yellow, 1);
    }
    if (d.found()) {
      for (size_t k = 0; k < d.matched_lines.size() && k < 2; ++k) {
        const Vec2 dir = d.matched_lines[k].direction;
        Line(canvas, d.pixel - 24.0 * dir, d.pixel + 24.0 * dir, green, 1);
      }
    } else {
      cv::putText(canvas, measurement::JunctionStatusName(d.status), Cv(vj.pixel + Vec2(4, -4)),
                  cv::FONT_HERSHEY_PLAIN, 0.8, red, 1, cv::LINE_AA);
    }
    cv::putText(canvas, std::to_string(vj.junction_id), Cv(vj.pixel + Vec2(4, 12)),
                cv::FONT_HERSHEY_PLAIN, 0.8, yellow, 1, cv::LINE_AA);
  }
  WriteImage(path, canvas);
}

// One magnified crop per junction in `dir`, with the SUSAN threshold each detection used.
void WriteCrops(const Image& image, const JunctionsResult& r,
                const measurement::SusanOptions& susan_options, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  VERGE_THROW_IF(ec, dir << ": cannot create folder (" << ec.message() << ")");
  for (size_t i = 0; i < r.junctions.size(); ++i) {
    const std::string path = (std::filesystem::path(dir) /
                              ("junction_" + std::to_string(r.junctions[i].junction_id) + ".png"))
                                 .string();
    measurement::SusanOptions susan = susan_options;
    if (r.detections[i].brightness_threshold > 0) {
      susan.brightness_threshold = r.detections[i].brightness_threshold;
    }
    WriteImage(path, JunctionCrop(image, r.junctions[i], r.detections[i], susan));
  }
}

// The command: predict, detect, print, then the overlay and the crops. `fixed_threshold`:
// --brightness-threshold was given (no noise-derived threshold).
int RunJunctions(const JunctionsArgs& args, bool fixed_threshold) {
  const Image image = ReadImage(args.image, /*grey=*/true);
  const CameraIntrinsics camera = ReadCameraYaml(args.camera);
  VERGE_THROW_IF(camera.width != image.width || camera.height != image.height,
                 args.camera << ": camera is " << camera.width << "x" << camera.height << " but "
                             << args.image << " is " << image.width << "x" << image.height);
  const Pose3 world_T_cam = ParsePose(args.pose, "--pose");
  cad::ImportOptions import_options;
  import_options.unit = cad::ParseLengthUnit(args.unit);
  const cad::Model model = cad::Model::Load(args.model, import_options);
  cad::ViewOptions view_options;
  view_options.window_half_size_px = args.window;
  JunctionsResult r;
  r.junctions = model.View(camera, world_T_cam, view_options).junctions;
  measurement::JunctionTrackerOptions tracker;
  tracker.window_half_size_px = args.window;
  tracker.susan.brightness_threshold = args.brightness_threshold;
  if (fixed_threshold) tracker.noise_threshold_multiple = 0.0;
  for (const cad::VisibleJunction& vj : r.junctions) {
    r.detections.push_back(measurement::DetectJunction(image, vj, tracker));
    r.found += r.detections.back().found();
  }
  if (args.json) {
    PrintJunctionsJson(args, r);
  } else {
    PrintJunctionsTable(r);
  }
  if (!args.overlay.empty()) {
    WriteOverlay(image, r, args.overlay);
    if (!args.quiet)
      std::fprintf(stderr, "verge junctions: overlay written to %s\n", args.overlay.c_str());
  }
  if (!args.crops.empty()) {
    WriteCrops(image, r, tracker.susan, args.crops);
    if (!args.quiet)
      std::fprintf(stderr, "verge junctions: %zu crops written to %s\n", r.junctions.size(),
                   args.crops.c_str());
  }
  return r.found > 0 || r.junctions.empty() ? 0 : 1;
}

}  // namespace

CommandJob SetupJunctions(CLI::App& sub) {
  auto args = std::make_shared<JunctionsArgs>();
  sub.add_option("--image", args->image, "Grey or colour image (PNG, PGM, JPEG, ...)")->required();
  sub.add_option("--model", args->model, "CAD file (OBJ, STL, PLY, glTF, ...)")->required();
  sub.add_option("--camera", args->camera,
                 "Camera intrinsics, OpenCV FileStorage YAML (camera_matrix, "
                 "distortion_coefficients, image_width, image_height)")
      ->required();
  sub.add_option("--pose", args->pose,
                 "world_T_cam: \"x,y,z,roll,pitch,yaw\" (m, deg) or \"x,y,z,qx,qy,qz,qw\"")
      ->required();
  sub.add_option("--unit", args->unit, "Length unit of the CAD file: m, cm or mm")
      ->capture_default_str();
  sub.add_option("--window", args->window, "Half size (px) of the search window")
      ->capture_default_str()
      ->check(CLI::Range(4, 1000));
  auto* threshold = sub.add_option("--brightness-threshold", args->brightness_threshold,
                                   "Fixed SUSAN brightness threshold t (grey levels); lower finds "
                                   "fainter edges. Default: from each window's noise, at most this")
                        ->capture_default_str()
                        ->check(CLI::Range(1.0, 128.0));
  AddJsonFlag(sub, &args->json, "every predicted junction with its detection");
  AddQuietFlag(sub, &args->quiet);
  sub.add_option("--overlay", args->overlay, "Write the image with predictions and detections");
  sub.add_option("--crops", args->crops,
                 "Write each junction's window, magnified, with its edges and lines, to DIR");
  return [args, threshold]() -> int { return RunJunctions(*args, threshold->count() > 0); };
}

}  // namespace verge::cli
