// The calibration record (io/calibration_record.hpp): every method's file read back to the same record, so
// that writing it again gives the same text byte for byte; every earlier version of the file (the entries
// each version wrote, docs/formats.md "Calibration file") read with its figures and the later entries at
// their defaults; and what is not a calibration refused with its JSON path.

#include "compasscal/io/calibration_record.hpp"
#include "compasscal/calibration/methods.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/sim/handheld.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <vector>

namespace compasscal::io {
namespace {

using nlohmann::json;

const std::map<std::string, std::string> kSource = {{"session", "s.csv"}, {"session_readings", "420"}};

/// A calibration of each kind the methods write: on the platform (error separation, joint, joint with soft
/// iron) and by hand (each model, with and without the six poses).
struct Files {
  std::map<std::string, CalibrationResult> results;
  std::map<std::string, std::string> text;
};

const Files& files() {
  static const Files f = [] {
    Files out;
    const Compass truth = paper_compass();
    const Session platform = simulate(truth, default_plan(), {5, 21});
    HandheldOptions with_poses;
    with_poses.seed = 22;
    HandheldOptions no_poses = with_poses;
    no_poses.pose_readings = 0;
    const Session hand = simulate_handheld(truth, with_poses).session;
    const Session hand_free = simulate_handheld(truth, no_poses).session;
    auto run = [&](const std::string& label, const std::string& method, const Session& s, MethodOptions mo) {
      std::string error;
      const auto calibrator = make_calibrator(method, mo, &error);
      ASSERT_TRUE(calibrator) << error;
      CalibrationResult r = calibrator->calibrate(s);
      ASSERT_TRUE(r.ok()) << label << ": " << r.message;
      out.text[label] = calibration_to_json(r, kSource);
      out.results[label] = std::move(r);
    };
    run("error-separation", "error-separation", platform, {});
    run("joint", "joint", platform, {});
    MethodOptions soft;
    soft.joint.soft_iron = true;
    run("joint-soft-iron", "joint", platform, soft);
    for (const char* m : {"sphere", "ellipsoid", "ellipsoid-ml", "auto"}) {
      run(m, m, hand, {});
      run(std::string(m) + "-no-poses", m, hand_free, {});
    }
    return out;
  }();
  return f;
}

TEST(CalibrationRecord, EveryMethodsFileReadsBackToTheSameText) {
  ASSERT_EQ(files().text.size(), 11u);
  for (const auto& [label, text] : files().text) {
    SCOPED_TRACE(label);
    const CalibrationRecord rec = calibration_record_from_json(text, label + ".json");
    EXPECT_EQ(to_json(rec), text);
    const CalibrationResult& original = files().results.at(label);
    EXPECT_TRUE(rec.has_quality);
    EXPECT_EQ(rec.source, kSource);
    EXPECT_EQ(rec.result.method, original.method);
    EXPECT_EQ(rec.result.status, CalibrationStatus::kOk);
    EXPECT_EQ(rec.result.parameters.names, original.parameters.names);
    EXPECT_EQ(rec.result.parameters.value, original.parameters.value);
    EXPECT_EQ(rec.result.parameters.covariance, original.parameters.covariance);
    EXPECT_EQ(rec.result.report->index(), original.report->index());
    EXPECT_EQ(rec.result.assumptions, original.assumptions);
    EXPECT_EQ(rec.result.quality.readings_used, original.quality.readings_used);
    EXPECT_EQ(rec.result.compass.mag.bias_lsb, original.compass.mag.bias_lsb);
    // The summary `calibrate` printed is the same from the record, after its first line (the method's
    // message, which the file does not hold).
    const std::string from_record = calibration_summary(rec.result), printed = calibration_summary(original);
    EXPECT_EQ(from_record.substr(from_record.find('\n')), printed.substr(printed.find('\n')));
  }
}

TEST(CalibrationRecord, TheMethodsReportIsTheRegistrysTypeForItsName) {
  const CalibrationRecord es = calibration_record_from_json(files().text.at("error-separation"), "es.json");
  const ErrorSeparationReport* e = report_of<ErrorSeparationReport>(es.result);
  ASSERT_NE(e, nullptr);
  const ErrorSeparationReport& original =
      *report_of<ErrorSeparationReport>(files().results.at("error-separation"));
  EXPECT_EQ(e->sweep_summaries.size(), original.sweeps.size());
  EXPECT_EQ(e->response[1].slope, original.response[1].slope);
  EXPECT_EQ(e->response[1].residual_std, original.response[1].residual_std);
  ASSERT_TRUE(e->acc && original.acc);
  EXPECT_EQ(e->acc->matrix_std, original.acc->matrix_std);

  const CalibrationRecord soft = calibration_record_from_json(files().text.at("joint-soft-iron"), "j.json");
  ASSERT_NE(report_of<JointReport>(soft.result), nullptr);
  EXPECT_TRUE(fitted_general_T(soft));
  EXPECT_FALSE(fitted_general_T(calibration_record_from_json(files().text.at("joint"), "j.json")));

  const CalibrationRecord hh = calibration_record_from_json(files().text.at("auto"), "a.json");
  const HandheldReport* h = report_of<HandheldReport>(hh.result);
  ASSERT_NE(h, nullptr);
  const HandheldReport& hh_original = *report_of<HandheldReport>(files().results.at("auto"));
  EXPECT_EQ(h->model, hh_original.model);
  EXPECT_EQ(h->candidates.size(), hh_original.candidates.size());
  EXPECT_EQ(h->poses.size(), hh_original.poses.size());
  EXPECT_EQ(h->dip_measured, hh_original.dip_measured);
}

/// A file as an earlier version wrote it: the current one without the entries added since.
std::string without(const std::string& text, const std::vector<std::vector<std::string>>& paths) {
  json doc = json::parse(text);
  for (const auto& path : paths) {
    json* j = &doc;
    for (std::size_t k = 0; k + 1 < path.size(); ++k) j = &(*j)[path[k]];
    j->erase(path.back());
  }
  return doc.dump(2);
}

TEST(CalibrationRecord, TheFirstVersionHasNeitherStatusNorParameters) {
  // The error-separation method alone, its uncertainties as independent standard errors per axis.
  const std::string v1 =
      without(files().text.at("error-separation"), {{"status"}, {"quality", "parameters"}});
  const CalibrationRecord rec = calibration_record_from_json(v1, "v1.json");
  EXPECT_EQ(rec.result.status, CalibrationStatus::kOk);
  const ErrorSeparationReport* es = report_of<ErrorSeparationReport>(rec.result);
  ASSERT_NE(es, nullptr);
  const ParameterVector& pv = rec.result.parameters;
  ASSERT_EQ(pv.size(), kCoreParameterCount);
  const json q = json::parse(v1)["quality"];
  for (int i = 0; i < 3; ++i)
    EXPECT_DOUBLE_EQ(pv.std_dev(kParamMagB + i),
                     q["magnetometer"]["axes"][std::size_t(i)]["bias_std"].get<double>());
  EXPECT_DOUBLE_EQ(pv.std_dev(kParamD), q["field"]["declination_std_deg"].get<double>());
  const std::optional<CalibrationUncertainty> u = uncertainty_of(rec);
  ASSERT_TRUE(u);
  EXPECT_EQ(u->mag_noise_lsb, q["mag_noise_lsb"].get<double>());
  // Written again, it is the current version: the same figures, with the status and the parameters.
  const json again = json::parse(to_json(rec));
  EXPECT_EQ(again["status"], "ok");
  EXPECT_EQ(again["quality"]["magnetometer"], q["magnetometer"]);
  EXPECT_EQ(again["quality"]["sweeps"], q["sweeps"]);
}

TEST(CalibrationRecord, EveryLaterVersionReadsWithItsNewerEntriesAtTheirDefaults) {
  // Joint files before the reference attitudes (2d04b8e .. b9d95c9): "reference_attitudes" absent.
  for (const char* label : {"joint", "joint-soft-iron"}) {
    SCOPED_TRACE(label);
    const std::string old = without(files().text.at(label), {{"quality", "joint", "reference_attitudes"}});
    const CalibrationRecord rec = calibration_record_from_json(old, "old.json");
    ASSERT_NE(report_of<JointReport>(rec.result), nullptr);
    EXPECT_FALSE(report_of<JointReport>(rec.result)->reference_attitudes);
    EXPECT_EQ(to_json(rec), files().text.at(label));  // the absent entry was false
  }
  // Hand-held files: the first (a1700a4), with the checks (3d9bb6c), with static segments (15d0c87).
  const std::vector<std::string> since_checks = {
      "coverage_cells",       "coverage_cells_total", "magnitude_outliers", "dip_outliers",
      "magnitude_worst_span", "dip_worst_span",       "down_coverage"};
  const std::vector<std::string> since_segments = {"static_segments"};
  const std::vector<std::string> since_run = {
      "candidates",   "balanced_samples",         "systematic_sigma",          "correlation_inflation",
      "dip_measured", "offset_significance_chi2", "offset_significance_limit", "mag_lag_s"};
  std::vector<std::vector<std::string>> v5, v4, v3;
  for (const auto& k : since_run) v5.push_back({"quality", "handheld", k});
  v4 = v5;
  for (const auto& k : since_segments) v4.push_back({"quality", "handheld", k});
  v3 = v4;
  for (const auto& k : since_checks) v3.push_back({"quality", "handheld", k});
  for (const auto& [label, text] : files().text) {
    if (!report_of<HandheldReport>(files().results.at(label))) continue;
    const HandheldReport& now = *report_of<HandheldReport>(files().results.at(label));
    if (!now.dip_measured) continue;  // every earlier version measured the dip
    for (const auto* version : {&v3, &v4, &v5}) {
      SCOPED_TRACE(label + " without " + std::to_string(version->size()) + " entries");
      const CalibrationRecord rec = calibration_record_from_json(without(text, *version), "old.json");
      const HandheldReport* h = report_of<HandheldReport>(rec.result);
      ASSERT_NE(h, nullptr);
      EXPECT_TRUE(h->dip_measured);
      EXPECT_EQ(h->dip_deg, now.dip_deg);
      EXPECT_EQ(h->coverage, now.coverage);
      EXPECT_EQ(h->model, now.model);
      EXPECT_TRUE(h->candidates.empty());
      EXPECT_TRUE(std::isnan(h->mag_lag_s));
      EXPECT_EQ(rec.result.parameters.covariance, files().results.at(label).parameters.covariance);
    }
  }
}

TEST(CalibrationRecord, ACompassFileIsARecordWithoutQuality) {
  const std::string text = compass_to_json(paper_compass());
  const CalibrationRecord rec = calibration_record_from_json(text, "truth.json");
  EXPECT_FALSE(rec.has_quality);
  EXPECT_FALSE(uncertainty_of(rec));
  EXPECT_TRUE(std::holds_alternative<std::monostate>(*rec.result.report));
  EXPECT_EQ(rec.result.compass.mag.bias_lsb, paper_compass().mag.bias_lsb);
}

std::string message_of(const std::string& text) {
  try {
    calibration_record_from_json(text, "c.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(CalibrationRecord, WhatIsNotACalibrationIsRefusedWithItsPath) {
  json doc = json::parse(files().text.at("joint"));
  json bad = doc;
  bad["quality"]["joint"]["soft_iron"] = "yes";
  EXPECT_NE(message_of(bad.dump()).find("quality.joint.soft_iron: true or false is needed"),
            std::string::npos)
      << message_of(bad.dump());
  bad = doc;
  bad["quality"]["mag_noise_lsb"] = -1.0;
  EXPECT_NE(message_of(bad.dump()).find("'mag_noise_lsb': an uncertainty must be a finite number >= 0"),
            std::string::npos);
  bad = doc;
  bad["quality"]["parameters"]["covariance"][0][1] = 1.0;
  EXPECT_NE(message_of(bad.dump()).find("quality.parameters.covariance: not symmetric"), std::string::npos);
  bad = doc;
  bad["quality"]["parameters"]["names"][3] = "mag_T_zz";
  EXPECT_NE(message_of(bad.dump()).find("quality.parameters.names[3]: expected \"mag_T_yx\""),
            std::string::npos)
      << message_of(bad.dump());
  EXPECT_NE(message_of("not json").find("c.json: not valid JSON"), std::string::npos)
      << message_of("not json");
}

}  // namespace
}  // namespace compasscal::io
