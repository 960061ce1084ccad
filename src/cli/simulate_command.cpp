// verge simulate [SCENE] --joints PAN,TILT,VL,VR [--robot-pose POSE] --out DIR
// Renders the stereo pair of the simulated head at the given encoder joint angles (degrees)
// on a robot at the given pose, and writes left.png, right.png and the TRUE cameras
// left_true.yaml, right_true.yaml into DIR. With no scene, the bundled mockup scene.
// stdout: the true joint angles and camera poses; stderr: messages.
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "verge/cad/import.hpp"
#include "verge/common/camera.hpp"
#include "verge/common/error.hpp"
#include "verge/common/image.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/simulation/scene.hpp"
#include "verge/simulation/simulated_head.hpp"

namespace verge::cli {

namespace {

measurement::JointVector ParseJointsDeg(const std::string& text) {
  std::string t = text;
  for (char& c : t) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(t);
  std::vector<double> v;
  double d;
  while (in >> d) v.push_back(d);
  VERGE_THROW_IF(!in.eof() || v.size() != 4,
                 "--joints: expected four numbers PAN,TILT,VL,VR in degrees, got '" << text << "'");
  for (double x : v) VERGE_THROW_IF(!std::isfinite(x), "--joints: '" << text << "' is not finite");
  return measurement::JointVector(DegToRad(v[0]), DegToRad(v[1]), DegToRad(v[2]), DegToRad(v[3]));
}

}  // namespace

CommandJob SetupSimulate(CLI::App& sub) {
  struct Args {
    std::string scene;
    std::string joints;
    std::string robot_pose;
    std::string out;
    bool json = false;
    bool quiet = false;
  };
  auto args = std::make_shared<Args>();
  sub.add_option("scene", args->scene,
                 "Scene file (JSON, docs/formats.md); default: the bundled mockup scene");
  sub.add_option("--joints", args->joints,
                 "Encoder joint angles PAN,TILT,VL,VR in degrees (vergence positive inwards)")
      ->required();
  sub.add_option("--robot-pose", args->robot_pose,
                 "Robot pose in the world: x,y,z,roll,pitch,yaw (m, deg) or x,y,z,qx,qy,qz,qw; "
                 "default: the scene's robot_pose");
  sub.add_option("--out", args->out, "Output folder (created if missing)")->required();
  AddJsonFlag(sub, &args->json, "the joints, the robot and camera poses and the files written");
  AddQuietFlag(sub, &args->quiet);
  return [args]() -> int {
    const std::string scene_path = args->scene.empty() ? DefaultScenePath() : args->scene;
    const simulation::Scene scene = simulation::LoadScene(scene_path);
    const measurement::JointVector joints = ParseJointsDeg(args->joints);
    cad::ImportOptions import;
    import.unit = scene.unit;
    auto mesh =
        std::make_shared<const cad::TriangleMesh>(cad::ImportMesh(scene.model_path, import));
    simulation::SimulatedHead head(mesh, scene);
    if (!args->robot_pose.empty()) head.SetRobotPose(ParsePose(args->robot_pose, "--robot-pose"));
    const measurement::HeadStatus status = head.MoveTo(joints);
    if (status != measurement::HeadStatus::kOk) {
      std::fprintf(stderr, "verge simulate: the head cannot move to %s deg: %s\n",
                   args->joints.c_str(), measurement::HeadStatusName(status));
      return 1;
    }
    measurement::StereoFrame frame;
    const measurement::HeadStatus grab = head.Grab(&frame);
    if (grab != measurement::HeadStatus::kOk) {
      std::fprintf(stderr, "verge simulate: grab failed: %s\n", measurement::HeadStatusName(grab));
      return 1;
    }
    std::error_code ec;
    std::filesystem::create_directories(args->out, ec);
    VERGE_THROW_IF(ec, args->out << ": cannot create the output folder (" << ec.message() << ")");
    const std::string dir = args->out + "/";
    WriteImage(dir + "left.png", frame.left);
    WriteImage(dir + "right.png", frame.right);
    WriteCameraYaml(dir + "left_true.yaml", scene.truth.left);
    WriteCameraYaml(dir + "right_true.yaml", scene.truth.right);
    const measurement::JointVector q = head.TrueJointAngles();
    const measurement::JointVector e = head.ReadEncoders();
    const std::vector<std::string> files = {dir + "left.png", dir + "right.png",
                                            dir + "left_true.yaml", dir + "right_true.yaml"};
    if (args->json) {
      auto deg = [](const measurement::JointVector& v) {
        return std::vector<double>{RadToDeg(v[0]), RadToDeg(v[1]), RadToDeg(v[2]), RadToDeg(v[3])};
      };
      Json j;
      j["scene"] = scene_path;
      j["model"] = scene.model_path;
      j["triangles"] = mesh->num_triangles();
      j["world_T_robot"] = PoseToJson(head.robot_pose());
      j["encoders_deg"] = deg(e);
      j["true_joints_deg"] = deg(q);
      j["world_T_cam_left"] = PoseToJson(head.WorldTCamera(measurement::Side::kLeft));
      j["world_T_cam_right"] = PoseToJson(head.WorldTCamera(measurement::Side::kRight));
      j["files"] = files;
      std::printf("%s\n", j.dump(2).c_str());
      return 0;
    }
    std::printf("scene: %s\nmodel: %s (%zu triangles)\n", scene_path.c_str(),
                scene.model_path.c_str(), mesh->num_triangles());
    std::printf("world_T_robot: %s\n", FormatPose(head.robot_pose()).c_str());
    std::printf("encoders_deg: %.4f %.4f %.4f %.4f\n", RadToDeg(e[0]), RadToDeg(e[1]),
                RadToDeg(e[2]), RadToDeg(e[3]));
    std::printf("true_joints_deg: %.4f %.4f %.4f %.4f\n", RadToDeg(q[0]), RadToDeg(q[1]),
                RadToDeg(q[2]), RadToDeg(q[3]));
    std::printf("world_T_cam_left: %s\n",
                FormatPose(head.WorldTCamera(measurement::Side::kLeft)).c_str());
    std::printf("world_T_cam_right: %s\n",
                FormatPose(head.WorldTCamera(measurement::Side::kRight)).c_str());
    std::printf("wrote: %sleft.png %sright.png %sleft_true.yaml %sright_true.yaml\n", dir.c_str(),
                dir.c_str(), dir.c_str(), dir.c_str());
    return 0;
  };
}

}  // namespace verge::cli
