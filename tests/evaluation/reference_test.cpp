#include "compasscal/evaluation/reference.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "support/handheld.hpp"
#include "support/reference.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

namespace compasscal {
namespace {

/// A compass with hard and soft iron and a rotated triad, in a field of D = 2.7, I = 44.1 deg (the paper's).
Compass distorted_compass() {
  Compass c = test::noise_free(paper_compass());
  c.mag.bias_lsb = Vec3(400.0, -300.0, 200.0);
  c.mag.soft_iron << 1.04, 0.02, -0.01, 0.02, 0.97, 0.015, -0.01, 0.015, 1.01;
  return c;
}

HandheldOptions free_samples(int n, std::uint64_t seed) {
  HandheldOptions o;
  o.samples = n;
  o.pose_readings = 0;
  o.seed = seed;
  return o;
}

TEST(ReferenceEvaluation, TheTrueCalibrationLeavesOnlyTheReferenceNoiseAndFindsTheOffset) {
  const Compass truth = distorted_compass();
  const HandheldSession hs = simulate_handheld(truth, free_samples(400, 11));
  // The reference's north 10 deg clockwise from the level frame's x: delta = D - 10 = -7.3 deg.
  const Session s = test::with_reference(hs, 10.0, 0.0, 1);
  ReferenceEvaluationOptions o;
  o.tilt = ReferenceTilt::kReference;
  const ReferenceEvaluation ev = evaluate_against_reference(truth, s, o);
  ASSERT_TRUE(ev.ok) << ev.message;
  EXPECT_EQ(ev.n, 400 - ev.skipped_near_vertical);
  EXPECT_EQ(ev.errors_deg.size(), std::size_t(ev.n));
  EXPECT_NEAR(ev.offset_deg, 2.7 - 10.0, 1e-9);
  EXPECT_LT(ev.rms_deg, 1e-9);
  // The accelerometer's tilt is the reference's on noise-free readings at rest.
  o.tilt = ReferenceTilt::kAccelerometer;
  const ReferenceEvaluation ea = evaluate_against_reference(truth, s, o);
  ASSERT_TRUE(ea.ok);
  EXPECT_LT(ea.rms_deg, 1e-9);
  EXPECT_LT(ea.pitch.max + ea.roll.max, 1e-9);
  // The uncalibrated stage is far off, and each stage is judged at its own offset.
  EXPECT_GT(ev.heading[int(MagStage::kRaw)].rms, 3.0);
  EXPECT_LT(ev.heading[int(MagStage::kAll)].rms, ev.heading[int(MagStage::kBias)].rms);
}

TEST(ReferenceEvaluation, ReferenceNoiseGivesItsOwnHeadingScatter) {
  const Compass truth = distorted_compass();
  const HandheldSession hs = simulate_handheld(truth, free_samples(2000, 12));
  const Session s = test::with_reference(hs, -30.0, 0.3, 2);
  ReferenceEvaluationOptions o;
  o.tilt = ReferenceTilt::kReference;
  const ReferenceEvaluation ev = evaluate_against_reference(truth, s, o);
  ASSERT_TRUE(ev.ok);
  // A turn of 0.3 deg per body axis moves the heading by 0.3 deg about the vertical plus what the tilt's
  // error does through the dip (tan I per deg of tilt across north, 0.97 at I = 44.1): a few tenths.
  EXPECT_GT(ev.rms_deg, 0.2);
  EXPECT_LT(ev.rms_deg, 0.8);
  EXPECT_NEAR(ev.offset_deg, 2.7 + 30.0, 4 * ev.offset_std_deg);
  EXPECT_NEAR(ev.offset_std_deg, ev.rms_deg / std::sqrt(double(ev.n)), 1e-12);
}

TEST(ReferenceEvaluation, AGivenDeclinationIsUsedAsIsAcrossTheWrap) {
  const Compass truth = distorted_compass();
  const HandheldSession hs = simulate_handheld(truth, free_samples(200, 13));
  // delta = 2.7 - (-177.3) = 180: the errors straddle +-180 when the offset is off.
  const Session s = test::with_reference(hs, -177.3, 0.0, 3);
  ReferenceEvaluationOptions o;
  o.tilt = ReferenceTilt::kReference;
  const ReferenceEvaluation est = evaluate_against_reference(truth, s, o);
  ASSERT_TRUE(est.ok);
  EXPECT_NEAR(std::abs(est.offset_deg), 180.0, 1e-9);
  EXPECT_LT(est.rms_deg, 1e-9);
  o.declination_deg = 179.0;
  const ReferenceEvaluation given = evaluate_against_reference(truth, s, o);
  EXPECT_FALSE(given.offset_estimated);
  EXPECT_EQ(given.offset_deg, 179.0);
  EXPECT_NEAR(given.rms_deg, 1.0, 1e-9);
  for (double e : given.errors_deg) EXPECT_NEAR(e, -1.0, 1e-9);
}

TEST(ReferenceEvaluation, HardIronAtLevelIsTheDeviationCardsOneCycleTerm) {
  Compass truth = test::noise_free(paper_compass());
  HandheldOptions ho = free_samples(600, 14);
  ho.coverage_deg = 10.0;  // all within 10 deg of level: the card's points
  const Session s = test::with_reference(simulate_handheld(truth, ho), 0.0, 0.0, 4);
  Compass cal = truth;
  cal.mag.bias_lsb += Vec3(40.0, -30.0, 0.0);  // a bias error the calibration does not know
  ReferenceEvaluationOptions o;
  o.tilt = ReferenceTilt::kReference;
  const ReferenceEvaluation ev = evaluate_against_reference(cal, s, o);
  ASSERT_TRUE(ev.ok && ev.deviation);
  const DeviationCard& c = (*ev.deviation)[int(MagStage::kAll)];
  EXPECT_EQ(c.terms, 5);
  EXPECT_EQ(c.n, ev.n);
  EXPECT_GT(std::hypot(c.B, c.C), 0.5);
  EXPECT_LT(std::hypot(c.D, c.E), 0.1 * std::hypot(c.B, c.C));
  // The true calibration has no card.
  const ReferenceEvaluation et = evaluate_against_reference(truth, s, o);
  EXPECT_LT(std::abs((*et.deviation)[int(MagStage::kAll)].B), 1e-9);
  ASSERT_EQ(ev.attitudes.size(), 1u);
  EXPECT_EQ(ev.attitudes[0].tilt_max_deg, 10.0);
}

TEST(ReferenceEvaluation, RefusesWhatItCannotEvaluateAndFiltersByPhase) {
  const Compass truth = distorted_compass();
  HandheldOptions ho = free_samples(50, 15);
  ho.pose_readings = 5;
  const HandheldSession hs = simulate_handheld(truth, ho);
  EXPECT_FALSE(evaluate_against_reference(truth, hs.session).ok);  // no reference columns
  Session s = test::with_reference(hs, 0.0, 0.0, 5);
  ReferenceEvaluationOptions o;
  o.phase = kPhaseHandheld;
  const ReferenceEvaluation ev = evaluate_against_reference(truth, s, o);
  ASSERT_TRUE(ev.ok);
  EXPECT_EQ(ev.n + ev.skipped_near_vertical, 50);
  EXPECT_EQ(ev.skipped_other_phase, 6);  // the six poses
  s.has_acc = false;
  EXPECT_FALSE(evaluate_against_reference(truth, s, o).ok);  // tilt from an accelerometer it has not
  o.tilt = ReferenceTilt::kReference;
  EXPECT_TRUE(evaluate_against_reference(truth, s, o).ok);
  for (Reading& r : s.readings) r.has_reference = false;
  const ReferenceEvaluation none = evaluate_against_reference(truth, s, o);
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.message.find("no point"), std::string::npos);
  CalibrationResult failed;
  EXPECT_FALSE(evaluate_against_reference(failed, s, o).ok);
}

TEST(DeviationCard, FitsOnlyTheTermsTheHeadingsDetermine) {
  // Three distinct headings, one of them three times a few thousandths apart (the 16 positions):
  // three terms, not five with coefficients in the thousands.
  const std::vector<double> ref = {0.0, 0.002, 359.998, 90.0, 180.0, 180.001};
  const std::vector<double> err = {0.10, 0.12, 0.09, -0.2, 0.3, 0.31};
  const auto c = fit_deviation_card(ref, err);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->terms, 3);
  EXPECT_EQ(c->D, 0.0);
  EXPECT_EQ(c->E, 0.0);
  EXPECT_LT(std::abs(c->A) + std::abs(c->B) + std::abs(c->C), 1.0);
  // One heading: A alone, the mean.
  const auto one = fit_deviation_card({45.0, 45.0005}, {0.2, 0.4});
  ASSERT_TRUE(one);
  EXPECT_EQ(one->terms, 1);
  EXPECT_NEAR(one->A, 0.3, 1e-12);
  // Eight headings: all five.
  std::vector<double> r8, e8;
  for (int k = 0; k < 8; ++k) r8.push_back(45.0 * k), e8.push_back(0.1 * std::sin(deg2rad(90.0 * k)));
  EXPECT_EQ(fit_deviation_card(r8, e8)->terms, 5);
  EXPECT_FALSE(fit_deviation_card({}, {}));
}

// ---- the session CSV's reference columns (docs/formats.md, "Reference attitudes") ----

Session read(const std::string& text) {
  return io::session_from_csv(io::parse_csv(text, "r.csv"));
}

std::string error_of(const std::string& text) {
  try {
    read(text);
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ReferenceColumns, EulerAnglesAndQuaternionsGiveTheSameAttitude) {
  const double yaw = 123.0, pitch = -20.0, roll = 35.0;
  const Mat3 R = R_l_b_from_euler(deg2rad(yaw), deg2rad(pitch), deg2rad(roll));
  const Eigen::Quaterniond q(R);
  const Session e =
      read(fmt::format("mag_x,mag_y,mag_z,ref_heading_deg,ref_pitch_deg,ref_roll_deg\n"
                       "1,2,3,{},{},{}\n4,5,6,,,\n",
                       yaw, pitch, roll));
  EXPECT_EQ(e.reference, ReferenceForm::kEuler);
  ASSERT_TRUE(e.readings[0].has_reference);
  EXPECT_FALSE(e.readings[1].has_reference);  // an empty row: no reference there
  EXPECT_LT((e.readings[0].R_ref_b - R).norm(), 1e-12);
  const Session qs = read(fmt::format("mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz\n1,2,3,{},{},{},{}\n",
                                      q.w(), q.x(), q.y(), q.z()));
  EXPECT_EQ(qs.reference, ReferenceForm::kQuaternion);
  EXPECT_LT((qs.readings[0].R_ref_b - R).norm(), 1e-12);
  // Written back in the form read, bit for bit.
  const Session back = read(io::session_to_csv(qs));
  EXPECT_EQ(back.readings[0].reference_values, qs.readings[0].reference_values);
  const std::string ecsv = io::session_to_csv(e);
  EXPECT_NE(ecsv.find("ref_heading_deg,ref_pitch_deg,ref_roll_deg"), std::string::npos);
  EXPECT_EQ(read(ecsv).readings[0].reference_values, e.readings[0].reference_values);
  EXPECT_FALSE(read(ecsv).readings[1].has_reference);
}

TEST(ReferenceColumns, PartialOrInvalidColumnsAreRefusedWithTheirLine) {
  EXPECT_NE(error_of("mag_x,mag_y,mag_z,ref_heading_deg,ref_pitch_deg\n1,2,3,4,5\n")
                .find("r.csv:1: missing column 'ref_roll_deg'"),
            std::string::npos);
  EXPECT_NE(error_of("mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qz\n1,2,3,1,0,0\n").find("missing column 'ref_qy'"),
            std::string::npos);
  EXPECT_NE(error_of("mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,ref_heading_deg\n1,2,3,1,0,0,0,0\n")
                .find("give one form"),
            std::string::npos);
  const std::string head = "mag_x,mag_y,mag_z,ref_heading_deg,ref_pitch_deg,ref_roll_deg\n";
  EXPECT_NE(
      error_of(head + "1,2,3,10,20,30\n1,2,3,10,,30\n").find("r.csv:3: column 'ref_pitch_deg' is empty"),
      std::string::npos);
  EXPECT_NE(error_of(head + "1,2,3,10,nan,30\n").find("'nan' is not a finite number (leave"),
            std::string::npos);
  EXPECT_NE(error_of(head + "1,2,3,10,91,30\n").find("column 'ref_pitch_deg': 91 deg is outside"),
            std::string::npos);
  EXPECT_NE(error_of(head + "1,2,3,10,0,180.5\n").find("'ref_roll_deg'"), std::string::npos);
  EXPECT_NE(error_of(head + "1,2,3,361,0,0\n").find("'ref_heading_deg'"), std::string::npos);
  EXPECT_NE(
      error_of("mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz\n1,2,3,0.9,0,0,0\n")
          .find("r.csv:2: the reference quaternion (ref_qw, ref_qx, ref_qy, ref_qz) has norm 0.9, not 1"),
      std::string::npos);
  // Within the tolerance it is normalised.
  const Session s = read("mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz\n1,2,3,0.9999,0,0,0\n");
  EXPECT_LT((s.readings[0].R_ref_b - Mat3::Identity()).norm(), 1e-12);
}

TEST(ReferenceColumns, APlatformFreeSessionKeepsItsPhases) {
  const Session s = read(
      "phase,mag_x,mag_y,mag_z,ref_heading_deg,ref_pitch_deg,ref_roll_deg\n"
      "moving,1,2,3,0,0,0\nstatic,1,2,3,0,0,0\n");
  EXPECT_EQ(s.readings[0].phase, "moving");
  EXPECT_EQ(s.readings[1].phase, "static");
  EXPECT_EQ(read(io::session_to_csv(s)).readings[1].phase, "static");
}

}  // namespace
}  // namespace compasscal
