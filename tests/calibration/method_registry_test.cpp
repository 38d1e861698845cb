// The method registry (calibration/methods.hpp): a method defined here, in this file alone, and registered
// with one line, runs through everything a built-in method does: the CLI's list and make_calibrator, the
// method study (compare), the calibration file and its summary, the evaluation, the report, the diff, apply
// and every export. The method ("mean-offset") is deliberately crude: the magnetometer's bias is the mean of
// the readings, its sensitivity their mean distance from it, its axes and the accelerometer's nominal; it has
// no report of its own (std::monostate).

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/methods.hpp"
#include "compasscal/core/batch.hpp"
#include "compasscal/core/heading.hpp"
#include "compasscal/evaluation/calibration_diff.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/evaluation/method_study.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/calibration_record.hpp"
#include "compasscal/io/export.hpp"
#include "compasscal/report/html_report.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace compasscal {
namespace {

/// The trivial method: everything a method must implement (Calibrator: name and calibrate).
class MeanOffsetCalibrator : public Calibrator {
 public:
  static constexpr int kMinReadings = 10;
  std::string name() const override { return "mean-offset"; }
  CalibrationResult calibrate(const Session& session) const override {
    CalibrationResult r;
    r.method = name();
    if (session.readings.size() < std::size_t(kMinReadings) || !session.has_acc) {
      r.status = CalibrationStatus::kInsufficientData;
      r.message = "mean-offset: at least 10 readings with an accelerometer are needed";
      return r;
    }
    Vec3 mag_mean = Vec3::Zero();
    double acc_norm = 0.0;
    for (const Reading& x : session.readings) mag_mean += x.mag, acc_norm += x.acc.norm();
    const double n = double(session.readings.size());
    mag_mean /= n;
    double radius = 0.0;
    for (const Reading& x : session.readings) radius += (x.mag - mag_mean).norm() / n;
    r.compass.name = "mean-offset";
    r.compass.mag.bias_lsb = mag_mean;
    r.compass.mag.sensitivity_lsb_per_unit = Vec3::Constant(radius);
    r.compass.acc.matrix = Mat3::Identity() * (n / acc_norm);
    r.compass.acc.offset_g = Vec3::Zero();
    r.parameters = core_parameters(r.compass.mag, r.compass.acc, r.compass.field);
    r.quality.readings_used = int(session.readings.size());
    r.assumptions.push_back("the readings' directions are spread evenly, so that their mean is the bias");
    r.status = CalibrationStatus::kOk;
    r.message = "bias from the readings' mean";
    return r;
  }
};

/// The one registry line (once per test process).
void register_mean_offset() {
  if (!find_method("mean-offset"))
    register_method(
        {"mean-offset", SessionKind::kPlatform,
         [](const MethodOptions&, std::string*) { return std::make_unique<MeanOffsetCalibrator>(); },
         std::monostate{}});
}

struct Fixture {
  Compass truth = paper_compass();
  Session session = simulate(truth, default_plan(), {5, 7});
  CalibrationResult result;
};

Fixture calibrated() {
  register_mean_offset();
  Fixture f;
  std::string error;
  const auto calibrator = make_calibrator("mean-offset", MethodOptions{}, &error);
  EXPECT_TRUE(calibrator) << error;
  if (calibrator) f.result = calibrator->calibrate(f.session);
  return f;
}

TEST(MethodRegistry, EveryMethodIsListedOnceWithItsSessionKind) {
  register_mean_offset();
  const std::vector<std::string> names = calibration_methods();
  EXPECT_EQ(
      std::vector<std::string>(names.begin(), names.begin() + 6),
      (std::vector<std::string>{"error-separation", "joint", "sphere", "ellipsoid", "ellipsoid-ml", "auto"}));
  EXPECT_EQ(std::count(names.begin(), names.end(), "mean-offset"), 1);
  EXPECT_TRUE(is_platform_method("error-separation"));
  EXPECT_TRUE(is_platform_method("joint"));
  EXPECT_TRUE(is_platform_method("mean-offset"));
  EXPECT_FALSE(is_platform_method("ellipsoid-ml:accel"));
  EXPECT_FALSE(is_platform_method("no-such-method"));
  // The report type of each built-in method is the one its results carry.
  EXPECT_TRUE(std::holds_alternative<JointReport>(find_method("joint")->report));
  EXPECT_TRUE(std::holds_alternative<HandheldReport>(find_method("auto")->report));
  EXPECT_TRUE(std::holds_alternative<std::monostate>(find_method("mean-offset")->report));
  MethodInfo again{
      "sphere", SessionKind::kPlatform,
      [](const MethodOptions&, std::string*) { return std::make_unique<MeanOffsetCalibrator>(); },
      std::monostate{}};
  EXPECT_THROW(register_method(again), std::invalid_argument);  // a known name
  again.name = "";
  EXPECT_THROW(register_method(again), std::invalid_argument);
}

TEST(MethodRegistry, AnUnknownNameIsRefusedWithTheList) {
  register_mean_offset();
  std::string error;
  EXPECT_FALSE(make_calibrator("mean-offest", MethodOptions{}, &error));
  EXPECT_NE(error.find("unknown method 'mean-offest'"), std::string::npos) << error;
  EXPECT_NE(error.find("auto, mean-offset"), std::string::npos) << error;
}

TEST(MethodRegistry, ARegisteredMethodRefusesWhatCannotDetermineIt) {
  register_mean_offset();
  Session few = simulate(paper_compass(), default_plan(), {1, 3});
  few.readings.resize(MeanOffsetCalibrator::kMinReadings - 1);
  const CalibrationResult r = make_calibrator("mean-offset", MethodOptions{}, nullptr)->calibrate(few);
  EXPECT_EQ(r.status, CalibrationStatus::kInsufficientData);
  EXPECT_TRUE(std::holds_alternative<std::monostate>(*r.report));
}

/// The calibration file and the summary: the common entries, none of another method's.
TEST(MethodRegistry, ARegisteredMethodWritesTheCalibrationFile) {
  const Fixture f = calibrated();
  ASSERT_TRUE(f.result.ok()) << f.result.message;
  const nlohmann::json doc =
      nlohmann::json::parse(io::calibration_to_json(f.result, {{"session", "mean_offset.csv"}}));
  EXPECT_EQ(doc["method"], "mean-offset");
  EXPECT_EQ(doc["status"], "ok");
  const nlohmann::json& q = doc["quality"];
  EXPECT_EQ(q["readings_used"], int(f.session.readings.size()));
  EXPECT_EQ(q["parameters"]["names"].size(), std::size_t(kCoreParameterCount));
  EXPECT_EQ(q["magnetometer"]["axes"].size(), 3u);
  for (const char* other : {"joint", "handheld", "sweeps"}) EXPECT_FALSE(q.contains(other)) << other;
  for (int i = 0; i < 3; ++i)
    EXPECT_DOUBLE_EQ(doc["magnetometer"]["bias_lsb"][std::size_t(i)].get<double>(),
                     f.result.compass.mag.bias_lsb[i]);
  const std::string summary = io::calibration_summary(f.result);
  EXPECT_EQ(summary.rfind("mean-offset: bias from the readings' mean\n", 0), 0u) << summary;
}

/// evaluate, the error budget, the report, diff, apply and export take the method's result as any other's.
TEST(MethodRegistry, ARegisteredMethodRunsThroughEvaluateReportDiffApplyAndExport) {
  const Fixture f = calibrated();
  ASSERT_TRUE(f.result.ok()) << f.result.message;
  const CalibrationResult es = ErrorSeparationCalibrator().calibrate(f.session);
  ASSERT_TRUE(es.ok()) << es.message;

  // evaluate: the crude method is worse than error separation on the same readings, and finite.
  const Evaluation ev = evaluate(f.result.compass, f.session, {&f.truth, true});
  const Evaluation ev_es = evaluate(es.compass, f.session, {&f.truth, true});
  const double rms = ev.heading[int(MagStage::kAll)].rms, rms_es = ev_es.heading[int(MagStage::kAll)].rms;
  EXPECT_TRUE(std::isfinite(rms));
  std::printf("mean-offset: heading RMS %.3f deg, error separation %.4f deg on the same readings\n", rms,
              rms_es);
  // Measured: 10.9 deg against 0.065 deg (x 167); the bound is that the method is crude, not its figure.
  EXPECT_GT(rms, 10.0 * rms_es) << "mean-offset " << rms << " deg, error separation " << rms_es << " deg";

  // The error budget and the report, on the method's file.
  const ErrorBudget budget = predict_error_budget(f.result.compass, uncertainty_of(f.result), ev, false);
  report::ReportInput in;
  in.cal = &f.result.compass;
  const io::CalibrationRecord record = io::calibration_record_from_json(
      io::calibration_to_json(f.result, {{"session", "mean_offset.csv"}}), "mean_offset.json");
  EXPECT_EQ(record.result.method, "mean-offset");
  in.record = &record;
  in.session = &f.session;
  in.evaluation = &ev;
  in.truth = &f.truth;
  in.budget = &budget;
  const report::ReportFiles page = report::make_report(in, "mean_offset");
  EXPECT_NE(page.html.find("mean-offset"), std::string::npos);
  EXPECT_EQ(page.html.find("id=\"joint\""), std::string::npos);
  EXPECT_EQ(page.csv.size(), std::size(report::kReportFigureNames));

  // diff against error separation: the bias group's size is the change of b.
  const CalibrationDiff d = compare_calibrations(es.compass, f.result.compass);
  ASSERT_FALSE(d.groups.empty());
  EXPECT_EQ(d.groups.front().group, "bias");
  EXPECT_DOUBLE_EQ(d.groups.front().size, (f.result.compass.mag.bias_lsb - es.compass.mag.bias_lsb).norm());

  // apply: the batch gives each reading's own heading.
  std::vector<Vec3> mag, acc;
  for (const Reading& x : f.session.readings) mag.push_back(x.mag), acc.push_back(x.acc);
  std::vector<HeadingSolution> out(mag.size());
  apply(f.result.compass, mag, acc, out);
  for (std::size_t i = 0; i < mag.size(); i += 97)
    EXPECT_NEAR(out[i].heading_deg, solve_heading(f.result.compass, mag[i], acc[i]).heading_deg, 1e-9) << i;

  // export: every format holds it (identity axes: nothing for the firmware formats to lose).
  io::ExportOptions eo;
  eo.lsb_per_gauss = 1090.0;
  eo.field_gauss = 0.5;
  eo.source = "mean_offset.json";
  for (const char* name : {"ardupilot", "px4", "c-header", "json"}) {
    const std::optional<io::ExportFormat> format = io::export_format_from_string(name);
    ASSERT_TRUE(format) << name;
    EXPECT_FALSE(io::export_calibration(f.result.compass, *format, eo).empty()) << name;
  }
}

/// compare: the study runs the registered method on the platform session beside a built-in one.
TEST(MethodRegistry, TheMethodStudyRunsARegisteredMethod) {
  register_mean_offset();
  StudyOptions o;
  o.methods = {"error-separation", "mean-offset"};
  o.trials = 2;
  o.threads = 1;
  const Study s = run_study(paper_compass(), o);
  ASSERT_EQ(s.methods.size(), 2u);
  EXPECT_EQ(s.methods[1].method, "mean-offset");
  EXPECT_EQ(s.methods[1].session, "platform");
  EXPECT_EQ(s.methods[1].trials_ok, 2) << s.methods[1].first_failure;
  EXPECT_GT(s.methods[1].all.rms, 10.0 * s.methods[0].all.rms);
}

}  // namespace
}  // namespace compasscal
