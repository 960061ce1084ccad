// End to end on rendered images of the bundled mockup: the simulated head renders, the CAD
// junction tracker detects, the loop verges and K(q) measures.
#include <cmath>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/measurement/simulation_rig.hpp"

namespace verge::measurement {
namespace {

struct Fixture {
  Scene scene;
  std::shared_ptr<const cad::Model> model;
};

Fixture Load() {
  Fixture f;
  f.scene = LoadScene(verge::test::DatasetPath("mockup/scene.json"));
  cad::ImportOptions import;
  import.unit = f.scene.unit;
  f.model = std::make_shared<const cad::Model>(cad::Model::Load(f.scene.model_path, import));
  return f;
}

// A junction at `range` +- 0.3 m from the scene's robot pose, seen by both true cameras
// when fixated, with both branches long in view.
int PickJunction(const Fixture& f, double range, Vec3* p_in_head) {
  const Pose3 world_T_head = f.scene.world_T_robot * f.scene.truth.robot_T_head;
  const HeadKinematics k(f.scene.truth.geometry);
  int best = -1;
  double best_len = 0;
  for (const cad::Junction& j : f.model->junctions()) {
    const Vec3 p = world_T_head.inverse() * j.position;
    if (std::abs(p.norm() - range) > 0.3) continue;
    const auto q = k.InverseFixate(p);
    if (!q) continue;
    const JointVector enc = k.EncoderFromTrue(*q);
    if ((enc.array().abs() > f.scene.spec.max_rad.array() - 0.05).any()) continue;
    double shortest = 1e9;
    for (Side s : {Side::kLeft, Side::kRight}) {
      const CameraIntrinsics& cam = s == Side::kLeft ? f.scene.truth.left : f.scene.truth.right;
      const cad::ViewResult v = f.model->View(cam, world_T_head * k.HeadTCamera(*q, s));
      double len = 0;
      for (const auto& vj : v.junctions) {
        if (vj.junction_id != j.id || vj.branch_lengths_px.size() < 2) continue;
        std::vector<double> l = vj.branch_lengths_px;
        std::sort(l.rbegin(), l.rend());
        len = l[1];
      }
      shortest = std::min(shortest, len);
    }
    if (shortest > best_len) best_len = shortest, best = j.id, *p_in_head = p;
  }
  return best;
}

TEST(VergingEndToEnd, RenderedJunctionAtTwoMetresWithinAFewMillimetres) {
  const Fixture f = Load();
  Vec3 p_true;
  const int id = PickJunction(f, 2.0, &p_true);
  ASSERT_GE(id, 0) << "no junction near 2 m in view";
  SimulationRig rig(f.model, f.scene, Observer::kRendered, 5);
  const Pose3 world_T_head = rig.WorldTHeadTrue();
  // The software knows the head (its true calibration): this isolates tracker + loop.
  const HeadCalibration& believed = f.scene.truth;
  auto det = rig.MakeJunctionDetector(id, world_T_head * p_true, world_T_head, believed, 6);
  VergeOptions o;
  o.junction_id = id;
  // Predicted 2 cm off, as from a pose guess.
  const VergeSummary s = Verge(rig.head(), *det, believed, p_true + Vec3(0.02, -0.01, 0.01), o);
  ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
  const double range = p_true.norm();
  const double range_err = s.p_in_head.norm() - range;
  const double limit = DepthSigmaLimit(range, believed.geometry.baseline_m,
                                       f.scene.spec.resolution_rad[kVergeLeft], 0.1, 800.0);
  RecordProperty("range_error_mm", std::to_string(1e3 * range_err));
  RecordProperty("error_3d_mm", std::to_string(1e3 * (s.p_in_head - p_true).norm()));
  // The physical limit at 2 m is ~6 mm (1 sigma) for a 0.1 px tracker; the rendered
  // tracker's centring is a few tenths of a pixel: 3 limit sigmas in range, and the lateral
  // error of a centred junction is under a few mm.
  EXPECT_LT(std::abs(range_err), 3 * limit) << s.BriefReport();
  EXPECT_LT((s.p_in_head - p_true).norm(), 3 * limit + 0.003) << s.BriefReport();
}

}  // namespace
}  // namespace verge::measurement
