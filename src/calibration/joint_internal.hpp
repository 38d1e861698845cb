#pragma once
// Pieces the joint method's two forms share (docs/method-joint.md): on the platform's encoders (joint.cpp)
// and on reference attitudes (joint_reference.cpp). Internal to the calibration layer.

#include "compasscal/calibration/joint.hpp"
#include "compasscal/core/session.hpp"

#include <ceres/crs_matrix.h>
#include <ceres/solver.h>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace compasscal::detail {

/// The convergence tolerances of a joint fit's solve (ceres::Solver::Options).
struct SolverTolerances {
  double function = 0.0, gradient = 0.0, parameter = 0.0;
};

/// The solver options both forms of the joint fit use: dense QR, one thread, silent, at most
/// `max_iterations`, stopping at `tolerances`.
ceres::Solver::Options joint_solver_options(int max_iterations, const SolverTolerances& tolerances);

/// A Ceres sparse matrix as a dense one.
Eigen::MatrixXd dense(const ceres::CRSMatrix& m);

/// 1.4826 times the median absolute value: the standard deviation of normal residuals, robust to outliers.
double robust_scale(std::vector<double> v);

/// Smallest / largest singular value of the columns `cols` of J, each scaled to unit norm (J3).
double identifiability(const Eigen::MatrixXd& J, const std::vector<int>& cols);

/// The columns of `cols` that make up the direction of J the data determine least (the right singular
/// vector of the column-scaled J with the smallest singular value): those whose component exceeds a third
/// of its largest, largest first. Names which parameter a rank-deficient fit cannot determine.
std::vector<int> least_determined_columns(const Eigen::MatrixXd& J, const std::vector<int>& cols);

/// J4's rank-one step: Y (9 x 3), Y(3 i + j, k) = T_ij H_k (the products a linear fit of m = T R^T H + b
/// gives), split into T and the unit H by its leading singular pair, the sign chosen so that det T > 0 (a
/// right-handed triad: (T, H) and (-T, -H) give the same readings, and only one of them has det T > 0).
void split_rank_one(const Eigen::Matrix<double, 9, 3>& Y, Mat3* T, Vec3* H);

/// The joint fit on reference attitudes in place of encoders (joint_reference.cpp, docs/method-joint.md
/// J8). Precondition: session.has_reference() and options.validate().
CalibrationResult calibrate_joint_with_reference(const Session& session, const JointOptions& options);

}  // namespace compasscal::detail
