#pragma once
// Internal to the hand-held methods: the calibration as a run of named steps (docs/method-handheld.md). Each
// step fills its part of the result or refuses, and the first refusal ends the calibration. The steps that
// select the readings, calibrate the accelerometer and find the rests are in handheld_run.cpp; those that fit
// the sphere and the models and choose among them in handheld_run_fit.cpp; the checks of the fit and the
// result written from it in handheld_run_result.cpp.

#include "compasscal/calibration/handheld.hpp"
#include "handheld_checks.hpp"
#include "handheld_fit.hpp"
#include "handheld_select.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace compasscal::handheld_detail {

CalibrationResult run_handheld(const HandheldCalibrationOptions& options, const Session& session);

/// Median of |x| times 1.4826: a standard deviation robust to outliers.
double robust_sigma(std::vector<double> x);

/// The rotation of L's polar decomposition L = U P (P symmetric positive definite).
Mat3 polar_rotation(const Mat3& L);

/// "turn it nose down (...); roll it onto its left side (...)": the advice of a coverage's largest missing
/// regions, at most `max` of them.
std::string advice_of(const DirectionCoverage& c, std::size_t max = 4);

using Step = std::optional<CalibrationResult>;  // a refusal, or nullopt to go on

/// One hand-held calibration of a session.
class HandheldRun {
 public:
  HandheldRun(const HandheldCalibrationOptions& options, const Session& session) : o_(options), s_(session) {
    r_.method = to_string(o_.model);
  }

  /// The steps in order.
  CalibrationResult run();

 private:
  HandheldReport& rep() { return std::get<HandheldReport>(*r_.report); }
  CalibrationResult refuse(CalibrationStatus status, std::string message, std::string parameter = {},
                           std::size_t line = 0) const;

  // handheld_run.cpp: the readings, the accelerometer, the rests and the samples.
  Step select_rows();
  Step check_saturation();
  Step find_poses();
  Step accelerometer_from_poses();
  Step find_rests();
  Step accelerometer_from_rests();
  Step collect_samples();
  Step decide_alignment();
  /// Whether reading i may be at rest: any when rests are not found by segments.
  bool may_be_at_rest(std::size_t i) const { return !by_segments_ || in_rest_[i]; }
  /// The accelerometer's output in g.
  Vec3 calibrated_acc(const Reading& x) const { return A_ * x.acc + A0_; }

  // handheld_run_fit.cpp: the sphere, the balance, the candidates, the model and its covariance.
  Step fit_sphere_and_coverage();
  Step balance();
  std::optional<CandidateFit> fit_candidate(HandheldModel model, const std::vector<FitSample>& x) const;
  MlProblem problem(Shape shape, bool dip, int max_iterations) const;
  static std::vector<Vec3> weighted_mags(const std::vector<FitSample>& x);
  void set_sigmas(const MlSolution& x, const std::vector<FitSample>& samples, MlProblem* p) const;
  Step choose_model();
  Step fit_model();
  Step start_model(const std::vector<Vec3>& mags, Shape* shape_out);
  CalibrationResult not_converged(const std::string& start) const;
  void honest_covariance();
  Step judge_against_recorded();
  double correction_chi2(bool with_shape, int dof, Eigen::MatrixXd* C_out, Eigen::VectorXd* t_out) const;
  void take_recorded(bool with_shape, bool predicts_better, double chi2, int dof);
  /// The coverage of the field's directions.
  double rep_c() const { return std::get<HandheldReport>(*r_.report).coverage; }

  // handheld_run_result.cpp: the checks of the fit, the lag, and the compass, parameters and words.
  Step check_spreads();
  Step judge_spread(const SpreadCheck& c, std::size_t checked, bool wide, bool may_refuse, bool robust,
                    const char* what);
  void measure_spreads(const std::vector<Vec3>& h);
  void estimate_magnetometer_lag();
  void write_compass();
  void write_parameters();
  void add_accelerometer_uncertainty(Eigen::MatrixXd* C) const;
  void write_words();

  const HandheldCalibrationOptions& o_;
  const Session& s_;
  CalibrationResult r_;
  std::vector<const Reading*> rows_;
  std::vector<int> segment_of_;
  double mag_noise_ = 0.0, acc_noise_ = 0.0;
  Mat3 A_ = Mat3::Identity();
  Vec3 A0_ = Vec3::Zero();
  Eigen::Matrix<double, 12, 12> acc_cov_ = Eigen::Matrix<double, 12, 12>::Zero();
  bool acc_calibrated_ = false;
  std::string acc_failure_ = "the session's readings at rest do not determine it";
  std::vector<char> in_rest_;
  bool by_segments_ = false;
  std::vector<FitSample> samples_, fit_;
  std::vector<std::size_t> fit_index_;  ///< each of fit_'s index in samples_ and rows_
  std::vector<Vec3> downs_;
  std::string why_not_align_;
  Vec3 b0_ = Vec3::Zero();
  double r0_ = 0.0;
  DirectionCoverage field_cov_, down_cov_;
  bool words_down_ = false;
  HandheldModel model_ = HandheldModel::kEllipsoidMl;
  bool rep_regularised_ = false;
  CrossValidation recorded_cv_, chosen_cv_;
  bool recorded_ = false;
  MlProblem pr_;
  MlSolution sol_;
};

}  // namespace compasscal::handheld_detail
