// Image faults on rendered images: the simulated head renders a wall with a block
// on it; the verging loop tracks one of the block's corners with the CAD junction tracker.
// Faults: an occluder plate that only the renderer knows (not in the CAD model), a grey blob
// painted over the junction, the junction's neighbourhood displaced (a mis-detection), and
// empty images. Each must end in a non-converged status or a point within 3 sigma; the
// displacement is checked to be a real fault (the loop follows it: catching it is the
// localiser's job).
#include <cstdio>
#include <memory>

#include "support/test_support.hpp"
#include "verge/cad/mesh.hpp"
#include "verge/cad/model.hpp"
#include "verge/measurement/cad_detector.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/fault_injection.hpp"
#include "verge/simulation/scene.hpp"
#include "verge/simulation/simulated_head.hpp"

namespace verge::measurement {
using namespace verge::simulation;
namespace {

constexpr double kChi2_3dof_3sigma = 14.16;  // P = 0.9973, as |x| <= 3 sigma in 1D

// A wall 2.6 m ahead of the head and a block standing out of it; the head at the origin
// of the world, looking along +x (robot and head frames are the world frame).
cad::TriangleMesh WallWithBlock() {
  cad::TriangleMesh mesh = cad::MakeBox(Vec3(2.6, -1.5, -1.0), Vec3(2.7, 1.5, 2.0));
  cad::Append(&mesh, cad::MakeBox(Vec3(2.2, -0.25, -0.1), Vec3(2.6, 0.35, 0.45)));
  return mesh;
}

struct RenderedRig {
  cad::TriangleMesh mesh = WallWithBlock();
  std::shared_ptr<const cad::Model> model;
  Scene scene;
  int junction_id = -1;
  Vec3 p_junction = Vec3::Zero();
  RenderedRig() {
    model = std::make_shared<const cad::Model>(cad::Model::FromMesh(mesh));
    scene.seed = 17;
    scene.UpdateTruth();
    // The block's front top-left corner (seen from the head): three lines meet there.
    const std::vector<int> near = model->NearestJunctions(Vec3(2.2, 0.35, 0.45), 1);
    if (!near.empty()) {
      for (const cad::Junction& j : model->junctions()) {
        if (j.id == near[0]) {
          junction_id = j.id;
          p_junction = j.position;
        }
      }
    }
  }
  VergeSummary Run(HeadDriver& head) const {
    CadJunctionDetector detector(model, junction_id, Pose3::Identity(), scene.truth);
    VergeOptions o;
    o.junction_id = junction_id;
    return Verge(head, detector, scene.truth, p_junction + Vec3(0.02, -0.015, 0.01), o);
  }
};

WorldProjector ProjectorOf(const SimulatedHead& sim) {
  return [&sim](Side s, const Vec3& p) {
    const CameraIntrinsics& cam =
        s == Side::kLeft ? sim.scene().truth.left : sim.scene().truth.right;
    return cam.Project(sim.WorldTCamera(s).inverse() * p);
  };
}

::testing::AssertionResult ConsistentOrFlagged(const VergeSummary& s, const Vec3& p_true) {
  if (s.status != VergeStatus::kConverged) return ::testing::AssertionSuccess();
  const Vec3 e = s.p_in_head - p_true;
  const double d2 = e.dot(s.covariance.ldlt().solve(e));
  if (d2 <= kChi2_3dof_3sigma) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "converged " << e.norm() * 1e3 << " mm from the truth, Mahalanobis^2 " << d2 << " ("
         << s.BriefReport() << ")";
}

void Report(const char* fault, const VergeSummary& s, const Vec3& p_true) {
  std::printf("[ faults ] rendered, %-28s %-18s error %.1f mm\n", fault, VergeStatusName(s.status),
              s.status == VergeStatus::kConverged ? (s.p_in_head - p_true).norm() * 1e3 : 0.0);
}

// The render-only occluder plate can draw each camera onto a different corner of it; the
// loop's stereo consistency gate then ends the fixation in STEREO_MISMATCH.
class RenderedFaults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { rig_ = new RenderedRig(); }
  static void TearDownTestSuite() {
    delete rig_;
    rig_ = nullptr;
  }
  static RenderedRig* rig_;
};
RenderedRig* RenderedFaults::rig_ = nullptr;

TEST_F(RenderedFaults, BaselineConvergesOnTheCorner) {
  ASSERT_GE(rig_->junction_id, 0);
  SimulatedHead sim(std::make_shared<const cad::TriangleMesh>(rig_->mesh), rig_->scene);
  const VergeSummary s = rig_->Run(sim);
  Report("none", s, rig_->p_junction);
  ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
  EXPECT_TRUE(ConsistentOrFlagged(s, rig_->p_junction));
}

TEST_F(RenderedFaults, OccluderNotInTheModelIsFlaggedOrHarmless) {
  ASSERT_GE(rig_->junction_id, 0);
  // A 12 cm plate half way between the head and the corner, rendered but not in the model.
  const Vec3 eye(0.0, 0.0, 0.14);
  auto mesh = std::make_shared<cad::TriangleMesh>(rig_->mesh);
  cad::Append(mesh.get(), MakeOccluderPlate(eye, rig_->p_junction, 0.5, 0.12));
  SimulatedHead sim(mesh, rig_->scene);
  const VergeSummary s = rig_->Run(sim);
  Report("occluder plate", s, rig_->p_junction);
  EXPECT_TRUE(ConsistentOrFlagged(s, rig_->p_junction));
}

TEST_F(RenderedFaults, BlobOverTheJunctionIsFlaggedOrHarmless) {
  ASSERT_GE(rig_->junction_id, 0);
  SimulatedHead sim(std::make_shared<const cad::TriangleMesh>(rig_->mesh), rig_->scene);
  FaultOptions o;
  ImageFault blob;
  blob.kind = ImageFault::Kind::kBlob;
  blob.p_in_world = rig_->p_junction;
  blob.radius_px = 20;
  o.image_faults = {blob};
  FaultyHead head(sim, o, nullptr, ProjectorOf(sim));
  const VergeSummary s = rig_->Run(head);
  Report("grey blob r=20 px", s, rig_->p_junction);
  EXPECT_GT(head.counters().frames_painted, 0);
  EXPECT_TRUE(ConsistentOrFlagged(s, rig_->p_junction));
}

TEST_F(RenderedFaults, EmptyImagesAreNotFound) {
  ASSERT_GE(rig_->junction_id, 0);
  SimulatedHead sim(std::make_shared<const cad::TriangleMesh>(rig_->mesh), rig_->scene);
  FaultOptions o;
  o.drop_probability = 1.0;
  o.drop_as_empty_image = true;
  FaultyHead head(sim, o);
  const VergeSummary s = rig_->Run(head);
  Report("empty left image", s, rig_->p_junction);
  EXPECT_NE(s.status, VergeStatus::kConverged) << s.BriefReport();
}

TEST_F(RenderedFaults, DisplacedJunctionIsFollowed) {
  ASSERT_GE(rig_->junction_id, 0);
  SimulatedHead sim(std::make_shared<const cad::TriangleMesh>(rig_->mesh), rig_->scene);
  FaultOptions o;
  ImageFault shift;
  shift.kind = ImageFault::Kind::kDisplace;
  shift.p_in_world = rig_->p_junction;
  shift.offset_in_world = Vec3(0.0, 0.0, -0.03);  // 3 cm down the block's edge
  shift.radius_px = 30;
  o.image_faults = {shift};
  FaultyHead head(sim, o, nullptr, ProjectorOf(sim));
  const VergeSummary s = rig_->Run(head);
  Report("junction displaced 3 cm", s, rig_->p_junction);
  // Either the tracker refuses the doctored window, or it follows the fake corner: then the
  // point is nearer the displaced position than the true one (the fault is real, and only
  // the localiser's gate can catch it).
  if (s.status == VergeStatus::kConverged) {
    const Vec3 fake = rig_->p_junction + shift.offset_in_world;
    EXPECT_LT((s.p_in_head - fake).norm(), (s.p_in_head - rig_->p_junction).norm())
        << s.BriefReport();
  }
}

}  // namespace
}  // namespace verge::measurement
