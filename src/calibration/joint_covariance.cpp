// The joint fit's steps after the solve (joint_run.hpp): what the solution determines, the covariance of the
// free blocks, the estimate and its parameter vector, and the declination's test.
#include "checks.hpp"
#include "compasscal/core/forward_model.hpp"
#include "joint_internal.hpp"
#include "joint_run.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>

namespace compasscal::detail::joint {

using St = CalibrationStatus;

int JointRun::block_size(const double* p) const {
  for (auto [q, n] : blocks_)
    if (q == p) return n;
  return 0;
}

int JointRun::block_offset(const double* p) const {
  for (std::size_t i = 0; i < cov_blocks_.size(); ++i)
    if (cov_blocks_[i] == p) return offset_[i];
  return -1;
}

std::vector<std::string> JointRun::tangent_names() const {
  std::vector<std::string> names;
  static const char* ax = "xyz";
  // The subset manifold's tangent coordinates are the free errors in index order.
  std::vector<int> free_sorted = free_platform_;
  std::sort(free_sorted.begin(), free_sorted.end());
  const Blocks& x = x_;
  for (const double* p : cov_blocks_) {
    const int n = problem_.ParameterBlockTangentSize(p);
    for (int k = 0; k < n; ++k) {
      if (p == x.t)
        names.push_back(fmt::format("mag_T_{}{}", ax[k / 3], ax[k % 3]));
      else if (p == x.k)
        names.push_back(fmt::format("the sensitivity of magnetometer axis {}", ax[k]));
      else if (p == x.b)
        names.push_back(fmt::format("mag_b_{}", ax[k]));
      else if (p == x.A)
        names.push_back(fmt::format("acc_A_{}{}", ax[k / 3], ax[k % 3]));
      else if (p == x.A0)
        names.push_back(fmt::format("acc_A0_{}", ax[k]));
      else if (p == x.di)
        names.push_back(k == 0 ? "field_D" : "field_I");
      else if (p == x.e)
        names.push_back(std::string("platform_") + kPlatformErrorNames[free_sorted[std::size_t(k)]]);
      else
        for (int i = 0; i < 3; ++i)
          if (p == x.u[i]) names.push_back(fmt::format("the direction of magnetometer axis {}", ax[i]));
    }
  }
  return names;
}

/// Which parameter the solution does not determine, by name: the Jacobian at the solution in the blocks'
/// tangent coordinates, tested before Ceres's covariance (whose own refusal names nothing).
Refused JointRun::undetermined_parameters(ceres::Covariance& covariance,
                                          const std::vector<std::pair<const double*, const double*>>& pairs) {
  const std::vector<std::string> names = tangent_names();
  ceres::Problem::EvaluateOptions eo;
  for (const double* p : cov_blocks_) eo.parameter_blocks.push_back(const_cast<double*>(p));
  ceres::CRSMatrix crs;
  eo.apply_loss_function = true;
  problem_.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  const Eigen::MatrixXd J = dense(crs);
  std::vector<int> cols(std::size_t(J.cols()));
  for (std::size_t c = 0; c < cols.size(); ++c) cols[c] = int(c);
  const bool determined =
      identifiability(J, cols) >= options_.min_identifiability && covariance.Compute(pairs, &problem_);
  if (determined) return {};
  std::vector<std::string> weak;
  for (int c : least_determined_columns(J, cols))
    if (std::size_t(c) < names.size() &&
        std::find(weak.begin(), weak.end(), names[std::size_t(c)]) == weak.end())
      weak.push_back(names[std::size_t(c)]);
  if (weak.empty()) weak.push_back("some parameter");
  const JointReport& jr = std::get<JointReport>(*res_.report);
  return Refusal{St::kNotIdentifiable,
                 fmt::format("the session does not determine {} at the solution (the Jacobian is rank "
                             "deficient along {}){}",
                             weak.front(), fmt::join(weak, " together with "),
                             jr.platform_freed.empty()
                                 ? ""
                                 : fmt::format("; hold the platform errors it freed ({}) or add positions "
                                               "that turn the case about other axes",
                                               fmt::join(jr.platform_freed, ", "))),
                 {"", 0, 0, weak.front()}};
}

/// The covariance of every free block (ambient coordinates), scaled by the misfit where it exceeds the noise.
Refused JointRun::compute_covariance() {
  for (auto [p, n] : blocks_) {
    if (problem_.IsParameterBlockConstant(p)) continue;
    cov_blocks_.push_back(p);
    offset_.push_back(ambient_);
    ambient_ += n;
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.num_threads = 1;
  // What is determined is decided on the column-scaled Jacobian (J3's test); Ceres's own test is on the
  // unscaled J^T J, whose condition the parameters' units (LSB against radians) and the weights' scatter
  // factors alone can take past its default of 1e-14.
  co.min_reciprocal_condition_number = 1e-24;
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (std::size_t i = 0; i < cov_blocks_.size(); ++i)
    for (std::size_t j = i; j < cov_blocks_.size(); ++j) pairs.push_back({cov_blocks_[i], cov_blocks_[j]});
  if (Refused r = undetermined_parameters(covariance, pairs)) return r;
  Eigen::MatrixXd& S = covariance_;
  S = Eigen::MatrixXd::Zero(ambient_, ambient_);
  for (std::size_t i = 0; i < cov_blocks_.size(); ++i)
    for (std::size_t j = i; j < cov_blocks_.size(); ++j) {
      const int ni = block_size(cov_blocks_[i]), nj = block_size(cov_blocks_[j]);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(ni, nj);
      covariance.GetCovarianceBlock(cov_blocks_[i], cov_blocks_[j], c.data());
      S.block(offset_[i], offset_[j], ni, nj) = c;
      if (i != j) S.block(offset_[j], offset_[i], nj, ni) = c.transpose();
    }
  // A misfit beyond the noise means the noise understates the errors: scale the covariance by it (from the
  // positions the loss kept), so that the standard errors stay honest.
  if (chi2_dof_inliers_ > 1.5) {
    S *= chi2_dof_inliers_;
    res_.notes.push_back(fmt::format(
        "the fit's misfit is {:.2f} x the noise (chi2 per degree of freedom): the standard errors are scaled "
        "by its root; a model error (soft iron, a moving field, an unmodelled platform error)?",
        chi2_dof_inliers_));
  }
  return {};
}

/// The estimate: the compass of the solution, the field in D in (-180, 180], I in [-90, 90].
Refused JointRun::fill_compass() {
  const Blocks& x = x_;
  Compass& c = res_.compass;
  c.name = "joint calibration";
  const Mat3 T = x.T();
  for (int i = 0; i < 3; ++i) {
    c.mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
    c.mag.axes.row(i) = T.row(i).normalized();
    c.mag.bias_lsb[i] = x.b[i];
    c.acc.offset_g[i] = x.A0[i];
    for (int j = 0; j < 3; ++j) c.acc.matrix(i, j) = x.A[3 * i + j];
  }
  c.mag.soft_iron = Mat3::Identity();
  c.mag.noise_lsb = sigma_mag_;
  c.acc.noise_lsb = sigma_acc_;
  const Vec3 H = field_direction(x.di[0], x.di[1]);
  c.field.declination_deg = rad2deg(std::atan2(H.y(), H.x()));
  c.field.inclination_deg = rad2deg(std::asin(std::clamp(H.z(), -1.0, 1.0)));
  c.field.magnitude = 1.0;
  c.field.unit = "He";
  c.platform = options_.start.platform;
  std::array<double, kPlatformErrorCount> e_est{};
  std::copy(std::begin(x.e), std::end(x.e), e_est.begin());
  c.platform.set_errors_rad(e_est);
  return {};
}

/// The parameter vector and its covariance: a linear map M from the ambient blocks.
Refused JointRun::fill_parameters() {
  const Blocks& x = x_;
  ParameterVector pv = core_parameters(res_.compass.mag, res_.compass.acc, res_.compass.field);
  for (int i = 0; i < kPlatformErrorCount; ++i) {
    pv.names.push_back(std::string("platform_") + kPlatformErrorNames[i]);
    pv.units.push_back("deg");
  }
  const int n_out = kCoreParameterCount + kPlatformErrorCount;
  pv.value.conservativeResize(n_out);
  for (int i = 0; i < kPlatformErrorCount; ++i) pv.value[kCoreParameterCount + i] = rad2deg(x.e[i]);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n_out, ambient_);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int row = kParamMagT + 3 * i + j;
      if (x.soft_iron) {
        M(row, block_offset(x.t) + 3 * i + j) = 1.0;
      } else {
        M(row, block_offset(x.k) + i) = x.u[i][j];  // d(k_i u_ij) / dk_i
        M(row, block_offset(x.u[i]) + j) = x.k[i];  // d(k_i u_ij) / du_ij
      }
      M(kParamAccA + 3 * i + j, block_offset(x.A) + 3 * i + j) = 1.0;
    }
  for (int i = 0; i < 3; ++i) {
    M(kParamMagB + i, block_offset(x.b) + i) = 1.0;
    M(kParamAccA0 + i, block_offset(x.A0) + i) = 1.0;
  }
  // D and I in degrees (the normalisation of fill_compass does not change them locally, I being within
  // (-90, 90)).
  M(kParamD, block_offset(x.di)) = 180.0 / kPi;
  M(kParamI, block_offset(x.di) + 1) = 180.0 / kPi;
  if (const int eo = block_offset(x.e); eo >= 0)
    for (int i = 0; i < kPlatformErrorCount; ++i) M(kCoreParameterCount + i, eo + i) = 180.0 / kPi;
  pv.covariance = M * covariance_ * M.transpose();
  res_.parameters = std::move(pv);
  return {};
}

/// J5: a declination the session does not determine is refused, as error separation refuses it.
Refused JointRun::check_declination() {
  const Compass& c = res_.compass;
  const DataCheckLimits limits;
  const double D_std = res_.parameters.std_dev(kParamD);
  if (auto why = undetermined_declination(c.field.declination_deg, D_std, c.field.inclination_deg, limits))
    return Refusal{
        St::kNotIdentifiable,
        90.0 - std::abs(c.field.inclination_deg) < limits.min_inclination_margin_deg
            ? *why
            : fmt::format("the declination is not determined: D = {:.1f} +- {:.1f} deg (at most {:g} "
                          "deg accepted), with chi2 per dof {:.3g}: the positions and the fit's "
                          "misfit leave north unknown",
                          c.field.declination_deg, D_std, limits.max_declination_std_deg,
                          std::get<JointReport>(*res_.report).chi2_dof),
        {"", 0, 0, "field_D"}};
  return {};
}

}  // namespace compasscal::detail::joint
