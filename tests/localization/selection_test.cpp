// The choice of junctions (selection.hpp): by information per junction (SelectDOptimal) and by
// information per second of head time (SelectPerSecond), on hand-made candidates.
#include "verge/localization/selection.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "verge/common/error.hpp"

namespace verge::localization {
namespace {

// A candidate whose fixation is at pan `pan_rad` (the other joints at 0) and whose
// information is `weight` on the translation axis `axis` (tangent order: dt, dtheta).
Candidate At(int id, double pan_rad, int axis, double weight) {
  Candidate c;
  c.junction_id = id;
  c.encoders = measurement::JointVector::Zero();
  c.encoders[measurement::kPan] = pan_rad;
  c.information = Mat6::Zero();
  c.information(axis, axis) = weight;
  return c;
}

const Mat6 kPrior = Mat6::Identity();  // 1 m / 1 rad: every candidate informs

TEST(SelectPerSecond, TakesTheNearJunctionWhenTheGainsAreEqual) {
  const measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  const std::vector<Candidate> cs = {At(0, 0.8, 0, 1e6), At(1, 0.05, 1, 1e6)};
  const std::vector<int> order =
      SelectPerSecond(cs, kPrior, 2, measurement::JointVector::Zero(), spec, 0.1);
  EXPECT_THAT(order, ::testing::ElementsAre(1, 0));
  // The batch choice by information alone has no reason to prefer it: equal gains, the
  // first index wins.
  EXPECT_EQ(SelectDOptimal(cs, kPrior, 1).front(), 0);
}

TEST(SelectPerSecond, TravelsFarForMuchMoreInformation) {
  const measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  // Log det gains of 23.0 (far, 1e10) against 6.9 nats (near, 1e3), for 0.77 s against
  // 0.18 s of visit (Euro-Head pan: 46 deg trapezoidal, 3 deg triangular, plus 0.1 s): 30
  // against 37 nats/s, so the near one first; at 1e30 the far one (69 nats, 89 nats/s).
  const std::vector<Candidate> cs = {At(0, 0.8, 0, 1e10), At(1, 0.05, 1, 1e3)};
  EXPECT_EQ(SelectPerSecond(cs, kPrior, 1, measurement::JointVector::Zero(), spec, 0.1).front(), 1);
  const std::vector<Candidate> far_rich = {At(0, 0.8, 0, 1e30), At(1, 0.05, 1, 1e3)};
  EXPECT_EQ(
      SelectPerSecond(far_rich, kPrior, 1, measurement::JointVector::Zero(), spec, 0.1).front(), 0);
}

TEST(SelectPerSecond, TimesEachVisitFromTheLastOneAndStopsAtTheCount) {
  const measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  // From pan 0, -0.3 and 0.3 are equally near and equally informative: the first.
  const std::vector<Candidate> cs = {At(0, -0.3, 0, 1e6), At(1, 0.3, 1, 1e6), At(2, 0.6, 2, 1e6),
                                     At(3, 0.31, 1, 1e6)};
  const std::vector<int> order =
      SelectPerSecond(cs, kPrior, 3, measurement::JointVector::Zero(), spec, 0.1);
  ASSERT_EQ(order.size(), 3u);
  EXPECT_EQ(order[0], 0);
  // From -0.3: 0.3 and 0.31 inform the same axis, 0.3 is nearer.
  EXPECT_EQ(order[1], 1);
  // From 0.3: 0.31 is next door but its axis is known now (0.7 nats); 0.6 informs a new one.
  EXPECT_EQ(order[2], 2);
  EXPECT_TRUE(SelectPerSecond(cs, kPrior, 0, measurement::JointVector::Zero(), spec, 0.1).empty());
  EXPECT_EQ(SelectPerSecond(cs, kPrior, 9, measurement::JointVector::Zero(), spec, 0.1).size(), 4u);
}

TEST(SelectPerSecond, RefusesAVisitWithoutTime) {
  const std::vector<Candidate> cs = {At(0, 0.1, 0, 1.0)};
  EXPECT_THAT(
      [&] {
        SelectPerSecond(cs, kPrior, 1, measurement::JointVector::Zero(),
                        measurement::HeadSpec::EuroHead(), 0.0);
      },
      ::testing::ThrowsMessage<Error>(::testing::HasSubstr("seconds_per_visit")));
}

}  // namespace
}  // namespace verge::localization
