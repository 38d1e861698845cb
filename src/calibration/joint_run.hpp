#pragma once
// The joint fit on the platform's encoders as a run of named steps (docs/method-joint.md): each step fills
// its part of the result or refuses, and the first refusal ends the calibration. The steps of the solve are
// in joint.cpp, those of the covariance and the parameter vector in joint_covariance.cpp. Internal to the
// calibration layer.

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/joint.hpp"
#include "joint_residuals.hpp"

#include <ceres/ceres.h>

#include <Eigen/Core>

#include <chrono>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace compasscal::detail::joint {

/// Why a step refused: the result's status, message (without the method's name) and hint.
struct Refusal {
  CalibrationStatus status;
  std::string message;
  StatusHint hint = {};
};
using Refused = std::optional<Refusal>;

/// The start's result when error separation cannot use the protocol: the closed-form linear solution
/// (docs/method-joint.md J4), the session screened for clipped readings, the noise from the repeats (else
/// from the fit's residuals). joint_linear_start.cpp.
CalibrationResult linear_start_result(const Session& session, const std::vector<PositionGroup>& groups,
                                      const ErrorSeparationOptions& options);

/// One joint fit on a session with the platform's columns and the accelerometer's. Holds pointers into
/// itself (the problem's blocks and costs): neither copied nor moved.
class JointRun {
 public:
  JointRun(const JointOptions& options, const Session& session, std::string method,
           std::chrono::steady_clock::time_point started);
  JointRun(const JointRun&) = delete;
  JointRun& operator=(const JointRun&) = delete;

  /// The steps in order.
  CalibrationResult run();

 private:
  // joint.cpp: the data, the start and the solve.
  Refused start();
  Refused measure_noise();
  Refused weigh_positions();
  Refused build_problem();
  Refused choose_platform_errors();
  Refused solve();
  Refused choose_right_handed_solution();
  Refused measure_residuals();
  // joint_covariance.cpp: what the solution determines, and the estimate with its covariance.
  Refused compute_covariance();
  Refused fill_compass();
  Refused fill_parameters();
  Refused check_declination();
  // joint.cpp: what was assumed and found.
  void finish();

  /// The robust loss on one position's block of six residuals; null for "none".
  ceres::LossFunction* make_loss() const;
  ceres::CostFunction* make_cost(const Position* p, bool general) const;
  /// The names of the free blocks' tangent coordinates, in the order of cov_blocks_.
  std::vector<std::string> tangent_names() const;
  /// Refuses with the parameters the Jacobian at the solution leaves undetermined, or nullopt.
  Refused undetermined_parameters(ceres::Covariance& covariance,
                                  const std::vector<std::pair<const double*, const double*>>& pairs);
  int block_size(const double* p) const;
  int block_offset(const double* p) const;

  const JointOptions& options_;
  const Session& session_;
  const std::chrono::steady_clock::time_point started_;
  CalibrationResult res_;
  std::vector<PositionGroup> groups_;  ///< the positions used for fitting (the eval phase left out)
  CalibrationResult start_;
  bool linear_start_ = false;  ///< started from the closed-form solution rather than error separation
  std::set<std::string> mountings_;
  double sigma_mag_ = 0.0, sigma_acc_ = 0.0;  ///< noise of one reading, LSB
  std::vector<Position> positions_;
  Blocks x_;
  ceres::Problem problem_;
  std::vector<std::pair<double*, int>> blocks_;
  std::vector<ceres::ResidualBlockId> ids_;
  std::vector<int> free_platform_, held_platform_;  ///< platform errors estimated / held, by index
  ceres::Solver::Summary summary_;
  double chi2_dof_inliers_ = 0.0;
  std::vector<const double*> cov_blocks_;  ///< the free blocks
  std::vector<int> offset_;                ///< each free block's offset in the ambient coordinates
  int ambient_ = 0;
  Eigen::MatrixXd covariance_;  ///< of the free blocks' ambient coordinates
};

}  // namespace compasscal::detail::joint
