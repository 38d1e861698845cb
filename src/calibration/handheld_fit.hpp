#pragma once
// Internal to the hand-held methods (docs/method-handheld.md): the maximum-likelihood problem of HH4-HH5 and
// the accelerometer's calibrations of HH6-HH7, used by handheld.cpp.

#include "compasscal/calibration/handheld.hpp"
#include "compasscal/core/poses.hpp"
#include "loss_function.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace compasscal::handheld_detail {

/// How the inverse magnetometer matrix L = T^-1 is parametrised: one scale (L = l I, the sphere), a
/// symmetric matrix (6: the ellipsoid, no rotation) or a general one (9: the ellipsoid and its rotation U to
/// the accelerometer's frame, L = U Q^(1/2)).
enum class Shape { kScalar, kSymmetric, kGeneral };
int shape_size(Shape s);
/// L from the shape's parameters, and the parameters of a given L (kSymmetric: of its symmetric part;
/// kScalar: the mean of its diagonal).
Mat3 shape_matrix(Shape s, const double* p);
std::vector<double> shape_parameters(Shape s, const Mat3& L);

/// One reading in the fit: the raw magnetometer output and, at rest, the calibrated down direction in the
/// accelerometer's frame (-f_b / |f_b|).
struct FitSample {
  Vec3 m = Vec3::Zero();
  bool has_down = false;
  Vec3 down = Vec3::Zero();
  std::size_t line = 0;
  /// HH11: 1, or 0 for a reading at rest kept for its dip residual alone (its geometric residual left out
  /// where balancing over the field's directions drops it).
  double mag_weight = 1.0;
};

struct MlProblem {
  Shape shape = Shape::kSymmetric;
  bool dip = false;            ///< the field-gravity residuals (HH5) and the dip angle I
  double mag_sigma_lsb = 1.0;  ///< HH4's residual noise
  double dip_sigma = 1e-3;     ///< HH5's residual noise (of sin of the angle)
  Loss loss = Loss::kCauchy;
  double loss_scale = 3.0;
  double shape_prior = 0.0;  ///< > 0: the shape held toward the sphere of radius prior_radius (HH8)
  double prior_radius = 1.0;
  int max_iterations = 100;
  /// HH4: the solve stops when a step would lower the cost (half chi^2, the residuals divided by their sigma)
  /// by less than about this: Ceres's function tolerance is this over half the number of residuals, which
  /// Ceres multiplies by the current cost (about half that number on clean readings, a few times more with
  /// disturbed ones). The estimate is then within about 0.01-0.02 standard errors of the optimum (the steps
  /// are Newton's in the loss, HH10b, so the next one would be far smaller).
  double cost_tolerance = 5e-5;
  /// false: the solve alone (a start for another solve), without the covariance, chi^2 and down-weighted
  /// count
  bool covariance = true;
  /// The reference formulation (HH10): one automatically differentiated residual block per residual with
  /// Ceres's own loss. false (the method's): the analytic rows summed into one block of normal equations.
  bool per_sample_blocks = false;
};

/// The estimate: L, b, I (radians), and the covariance of [vec(L) row by row (9), b (3), I (1)].
struct MlSolution {
  Mat3 L = Mat3::Identity();
  Vec3 b = Vec3::Zero();
  double I = 0.0;
  Eigen::MatrixXd covariance;  ///< 13 x 13; zero rows and columns for what the shape holds fixed
  bool covariance_ok = false;
  std::string termination;
  bool converged = false;
  int iterations = 0;
  double initial_cost = 0.0;  ///< Ceres's cost at the start (0.5 sum rho, the prior's included)
  double chi2_dof = 0.0;
  int downweighted = 0;
  double seconds = 0.0;
};

/// HH4-HH5: solves (max_iterations > 0) or only evaluates the covariance at the start (max_iterations == 0).
MlSolution solve_ml(const MlProblem& problem, const std::vector<FitSample>& samples, const MlSolution& start);

/// [vec(L) row by row (9), b (3), I (1)] from the problem's free parameters [shape, b, (I)]: d full / d free.
Eigen::Matrix<double, 13, Eigen::Dynamic> ml_parameter_map(const MlProblem& problem);

/// HH4's geometric residual (LSB) of every sample, and HH5's dip residual (unless dip is null) of those with
/// a down direction, in order (the rows of handheld_residual.hpp).
void ml_residuals(const Mat3& L, const Vec3& b, double I, const std::vector<FitSample>& samples,
                  std::vector<double>* geometric, std::vector<double>* dip);

/// HH10: Ceres's Corrector (Triggs et al.) on one scalar residual r with rho = [rho, rho', rho''] at r^2: the
/// robustified residual is residual_scale r, its Jacobian jacobian_scale J, its cost 0.5 rho.
struct RobustScale {
  double residual_scale = 1.0;
  double jacobian_scale = 1.0;
  double rho = 0.0;
};
RobustScale robust_scale(double r, const double rho[3]);

/// HH10: the left Jacobian of SO(3) at the angle-axis a: d(exp([a]x) w)/da = -[exp([a]x) w]x J_l(a).
Mat3 so3_left_jacobian(const Vec3& a);

/// HH5 for a shape held fixed: the rotation U (Ceres's angle-axis, started at 0) and the dip I minimising
/// sum rho((U w_k . down_k - sin I)^2), w_k = L (m_k - b) / |L (m_k - b)|, rho Cauchy at 0.01. Returns U;
/// I is the start on entry. max_rows > 0: of more samples with a down direction, every k-th, at most
/// max_rows (where the result is only the start of the ML fit, which refines it on every reading).
/// per_sample_blocks: the reference formulation (automatic differentiation).
Mat3 align_rotation(const std::vector<FitSample>& samples, const Mat3& L, const Vec3& b, double* I,
                    bool per_sample_blocks = false, std::size_t max_rows = 0);

/// HH6: the accelerometer's 12 parameters from the six poses' segment means; the surface's tilt fitted as a
/// nuisance (2 per pose) when every pose has two placements or more (alternate placements turned 180 deg).
struct PoseFit {
  bool ok = false;
  std::string message;
  Mat3 A = Mat3::Identity();
  Vec3 A0 = Vec3::Zero();
  Eigen::Matrix<double, 12, 12> covariance = Eigen::Matrix<double, 12, 12>::Zero();  ///< vec(A) rows, A0
  bool tilt_fitted = false;
  double tilt_deg = -1.0;
  double residual_rms_g = 0.0;
};
PoseFit fit_poses(const std::vector<PoseSegment>& segments, double acc_sigma_lsb);

/// HH7: offset and scale of each axis from readings at rest (|A a + A0| = 1 g, A diagonal), robustly.
struct StaticFit {
  bool ok = false;
  std::string message;
  Mat3 A = Mat3::Identity();
  Vec3 A0 = Vec3::Zero();
  Eigen::Matrix<double, 12, 12> covariance = Eigen::Matrix<double, 12, 12>::Zero();
  double residual_std_g = 0.0;
};
StaticFit fit_static(const std::vector<Vec3>& acc_raw);

}  // namespace compasscal::handheld_detail
