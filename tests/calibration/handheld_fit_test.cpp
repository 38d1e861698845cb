// The hand-held fit's fast formulation (docs/method-handheld.md HH10) against its reference: the rows' hand
// derivatives against automatic differentiation of their values at random points, the batch against the
// single row, the loss formulas and the
// Corrector against Ceres's own, the left Jacobian of SO(3) against automatic differentiation, the
// normal-equations block against one automatically differentiated block per residual (same optimum,
// covariance, no more iterations) on simulated readings with outliers, HH4's stopping rule, and the cube map
// of the coverage cells against the search over all 80 cells.

#include "calibration/handheld_checks.hpp"

#include "calibration/handheld_fit.hpp"
#include "calibration/handheld_residual.hpp"
#include "calibration/handheld_select.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <random>

namespace compasscal::handheld_detail {
namespace {

Mat3 random_matrix(std::mt19937_64& rng, double scale, double spread) {
  std::normal_distribution<double> g;
  Mat3 M = Mat3::Identity();
  for (int i = 0; i < 9; ++i) M(i / 3, i % 3) += spread * g(rng);
  return scale * M;
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Vec3(g(rng), g(rng), g(rng)).normalized();
}

/// HH4's and HH5's residuals written out again from their definitions: e = (|w| - 1) / |L^T w / |w||,
/// w = L (m - b); r = w . down / |w| - sin I.
double geometric_of(const Mat3& L, const Vec3& b, const Vec3& m) {
  const Vec3 w = L * (m - b);
  return (w.norm() - 1.0) / (L.transpose() * w / w.norm()).norm();
}
double dip_of(const Mat3& L, const Vec3& b, double I, const Vec3& m, const Vec3& down) {
  const Vec3 w = L * (m - b);
  return w.dot(down) / w.norm() - std::sin(I);
}

/// The derivatives of the rows by automatic differentiation of their own values: by vec(L) (9), b (3), I,
/// down (3) and the scale eps of m - b (m = b + (1 + eps) (m - b), eps = 0).
using Jet17 = ceres::Jet<double, 17>;
MlRow<Jet17> jet_row(const Mat3& L, const Vec3& b, double I, const Vec3& m, const Vec3& down) {
  Eigen::Matrix<Jet17, 3, 3> Lj;
  Jet17 bj[3], mj[3], dj[3];
  for (int i = 0; i < 9; ++i) Lj(i / 3, i % 3) = Jet17(L(i / 3, i % 3), i);
  const Jet17 Ij(I, 12), eps(0.0, 16);
  for (int c = 0; c < 3; ++c) {
    bj[c] = Jet17(b[c], 9 + c);
    dj[c] = Jet17(down[c], 13 + c);
    mj[c] = bj[c] + (1.0 + eps) * (m[c] - bj[c]);
  }
  MlRow<Jet17> row;
  ml_row(Lj, bj, sin(Ij), mj, dj, true, false, &row);
  return row;
}

TEST(HandheldFit, RowDerivativesMatchAutomaticDifferentiationAtRandomPoints) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    // L about 1 / (gain 2000 LSB), readings at radius about 2000 LSB off a bias of a few hundred LSB, and a
    // few far off the ellipsoid (the residual's nonlinear part matters there).
    const Mat3 L = random_matrix(rng, 1.0 / 2000.0, 0.2);
    const Vec3 b(300 * u(rng), 300 * u(rng), 300 * u(rng));
    const double radius = trial % 5 == 0 ? 1.5 : 1.0 + 0.02 * u(rng);
    const Vec3 m = b + L.inverse() * (radius * random_unit(rng)), down = random_unit(rng);
    const double I = 1.2 * u(rng);
    MlRow<double> row;
    ml_row(L, b.data(), std::sin(I), m.data(), down.data(), true, true, &row);
    const MlRow<Jet17> jet = jet_row(L, b, I, m, down);
    const double e = geometric_of(L, b, m), r = dip_of(L, b, I, m, down);
    EXPECT_NEAR(row.e, e, 1e-9 * std::max(1.0, std::abs(e))) << trial;
    EXPECT_NEAR(jet.e.a, e, 1e-9 * std::max(1.0, std::abs(e))) << trial;
    EXPECT_NEAR(row.r, r, 1e-14) << trial;
    for (int i = 0; i < 9; ++i) {
      EXPECT_NEAR(row.de_dL[i], jet.e.v[i], 1e-9 * std::abs(jet.e.v[i]) + 1e-6) << trial << " L" << i;
      EXPECT_NEAR(row.dr_dL[i], jet.r.v[i], 1e-9 * std::abs(jet.r.v[i]) + 1e-9) << trial << " L" << i;
    }
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(row.de_db[i], jet.e.v[9 + i], 1e-9 * std::abs(jet.e.v[9 + i]) + 1e-12) << trial;
      EXPECT_NEAR(row.dr_db[i], jet.r.v[9 + i], 1e-9 * std::abs(jet.r.v[9 + i]) + 1e-15) << trial;
      EXPECT_NEAR(row.u[i], jet.r.v[13 + i], 1e-14) << trial;  // dr/ddown (HH5b)
      EXPECT_EQ(jet.e.v[13 + i], 0.0);
    }
    EXPECT_NEAR(-std::cos(I), jet.r.v[12], 1e-14);  // dr/dI
    EXPECT_EQ(jet.e.v[12], 0.0);
    EXPECT_NEAR(row.e_per_scale, jet.e.v[16], 1e-9 * std::abs(jet.e.v[16])) << trial;  // HH13
    EXPECT_NEAR(jet.r.v[16], 0.0, 1e-14);  // (a change of magnitude leaves the direction)
  }
}

TEST(HandheldFit, LossFormulasAreCeresOwn) {
  for (const double a : {0.5, 3.0}) {
    const ceres::CauchyLoss cauchy(a);
    const ceres::HuberLoss huber(a);
    const RobustLoss mc = RobustLoss::named(Loss::kCauchy, a), mh = RobustLoss::named(Loss::kHuber, a);
    for (const double s : {0.0, 1e-6, 0.1, 1.0, 8.9, 9.0, 9.1, 50.0, 1e4}) {
      double want[3], got[3];
      cauchy.Evaluate(s, want);
      mc.evaluate(s, got);
      for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(got[k], want[k]) << "cauchy s=" << s << " k=" << k;
      mc.evaluate(s, got, false);  // the derivatives alone
      for (int k = 1; k < 3; ++k) EXPECT_DOUBLE_EQ(got[k], want[k]);
      huber.Evaluate(s, want);
      mh.evaluate(s, got);
      for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(got[k], want[k]) << "huber s=" << s << " k=" << k;
    }
  }
  double rho[3];
  RobustLoss::named(Loss::kNone, 1.0).evaluate(4.0, rho);
  EXPECT_EQ(rho[0], 4.0);
  EXPECT_EQ(rho[1], 1.0);
  EXPECT_EQ(rho[2], 0.0);
}

/// A convex loss (rho'' > 0), which takes the Corrector's second-order branch.
class ConvexLoss : public ceres::LossFunction {
 public:
  void Evaluate(double s, double rho[3]) const override {
    rho[0] = s + 0.1 * s * s;
    rho[1] = 1.0 + 0.2 * s;
    rho[2] = 0.2;
  }
};

/// r(x) = x0 x1 - 1.5 (one residual, two parameters).
struct Product {
  template <typename T>
  bool operator()(const T* x, T* r) const {
    r[0] = x[0] * x[1] - T(1.5);
    return true;
  }
};

TEST(HandheldFit, CorrectorIsCeresOwnOnBothBranches) {
  // Ceres's corrected residual and Jacobian of one residual block, against robust_scale.
  for (const int which : {0, 1, 2}) {
    for (const double x1 : {0.3, 2.0, 7.0}) {
      double x[2] = {1.1, x1};
      ceres::Problem::Options po;
      po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
      ceres::Problem problem(po);
      ceres::LossFunction* loss = which == 0   ? static_cast<ceres::LossFunction*>(new ConvexLoss)
                                  : which == 1 ? static_cast<ceres::LossFunction*>(new ceres::CauchyLoss(1.0))
                                               : static_cast<ceres::LossFunction*>(new ceres::HuberLoss(1.0));
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Product, 1, 2>(new Product), loss, x);
      double cost = 0.0;
      std::vector<double> res;
      ceres::CRSMatrix J;
      problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, &res, nullptr, &J);
      const double r = x[0] * x[1] - 1.5;
      double rho[3];
      loss->Evaluate(r * r, rho);
      const RobustScale c = robust_scale(r, rho);
      EXPECT_NEAR(res[0], c.residual_scale * r, 1e-14) << which << " " << x1;
      EXPECT_NEAR(J.values[0], c.jacobian_scale * x[1], 1e-13) << which << " " << x1;
      EXPECT_NEAR(J.values[1], c.jacobian_scale * x[0], 1e-13) << which << " " << x1;
      EXPECT_NEAR(cost, 0.5 * c.rho, 1e-13);
      // The second-order branch (rho'' > 0) scales residual and Jacobian differently, the first alike.
      if (which == 0)
        EXPECT_LT(c.residual_scale, c.jacobian_scale);
      else
        EXPECT_EQ(c.residual_scale, c.jacobian_scale);
    }
  }
}

struct RotatedDot {
  Vec3 w, down;
  template <typename T>
  bool operator()(const T* a, T* r) const {
    const T wt[3] = {T(w.x()), T(w.y()), T(w.z())};
    T uw[3];
    ceres::AngleAxisRotatePoint(a, wt, uw);
    r[0] = uw[0] * T(down.x()) + uw[1] * T(down.y()) + uw[2] * T(down.z());
    return true;
  }
};

TEST(HandheldFit, LeftJacobianOfSo3MatchesAutomaticDifferentiation) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 100; ++trial) {
    const double angle = trial < 10 ? 1e-6 * trial : 0.03 * trial;  // through the series' range too
    const Vec3 a = angle * random_unit(rng);
    const Vec3 w = random_unit(rng), down = random_unit(rng);
    ceres::AutoDiffCostFunction<RotatedDot, 1, 3> f(new RotatedDot{w, down});
    double r, j[3];
    double* jp[1] = {j};
    const double* p[1] = {a.data()};
    ASSERT_TRUE(f.Evaluate(p, &r, jp));
    Mat3 U;
    ceres::AngleAxisToRotationMatrix(a.data(), ceres::ColumnMajorAdapter3x3(U.data()));
    const Vec3 analytic = so3_left_jacobian(a).transpose() * (U * w).cross(down);
    // (Ceres's rotation is first order below an angle of 1e-8 rad or so, hence 1e-9 and not 1e-15.)
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(analytic[i], j[i], 1e-9) << trial;
  }
}

/// Readings of an ellipsoid rotated to the accelerometer, with noise and a few disturbed readings.
std::vector<FitSample> simulated_samples(std::mt19937_64& rng, int n, Mat3* L, Vec3* b, double* I,
                                         double spread = 0.1) {
  std::normal_distribution<double> g;
  *L = random_matrix(rng, 1.0 / 2500.0, spread);
  *b = Vec3(400 * g(rng), 400 * g(rng), 400 * g(rng));
  *I = 0.9;
  const Vec3 H(std::cos(*I), 0.0, std::sin(*I));
  const Mat3 T = L->inverse();
  std::vector<FitSample> out;
  for (int k = 0; k < n; ++k) {
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    const Mat3 R = q.normalized().toRotationMatrix();  // R_l_b
    FitSample x;
    Vec3 h = R.transpose() * H;
    if (k % 33 == 0) h += 0.2 * random_unit(rng);  // 3 % disturbed by 20 % of the field
    x.m = T * h + *b + 2.0 * Vec3(g(rng), g(rng), g(rng));
    x.has_down = k % 4 != 3;
    x.down = (R.transpose() * Vec3::UnitZ() + 1e-3 * Vec3(g(rng), g(rng), g(rng))).normalized();
    x.line = std::size_t(k + 2);
    out.push_back(x);
  }
  return out;
}

/// The batch (arrays over readings, HH10c) is the same template as the single row: the same numbers.
TEST(HandheldFit, BatchRowsAreTheSingleRows) {
  std::mt19937_64 rng(12);
  Mat3 L;
  Vec3 b;
  double I;
  std::vector<FitSample> samples = simulated_samples(rng, 300, &L, &b, &I);
  int calls = 0;
  for_each_row_batch(L, b, I, samples, true, true, [&](const RowBatch& x, const MlRow<RowArray>& rows) {
    ++calls;
    for (int i = 0; i < x.size; ++i) {
      const FitSample& s = samples[x.first + std::size_t(i)];
      MlRow<double> one;
      ml_row(L, b.data(), std::sin(I), s.m.data(), s.down.data(), true, true, &one);
      const double tol = 1e-15 * std::max(1.0, std::abs(one.e));
      EXPECT_NEAR(rows.e[i], one.e, tol);
      EXPECT_NEAR(rows.r[i], one.r, 1e-15);
      EXPECT_EQ(x.has_down[i], s.has_down ? 1.0 : 0.0);
      for (int c = 0; c < 9; ++c) {
        EXPECT_NEAR(rows.de_dL[c][i], one.de_dL[c], 1e-13 * std::abs(one.de_dL[c]) + 1e-300);
        EXPECT_NEAR(rows.dr_dL[c][i], one.dr_dL[c], 1e-13 * std::abs(one.dr_dL[c]) + 1e-300);
      }
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(rows.de_db[c][i], one.de_db[c], 1e-13 * std::abs(one.de_db[c]) + 1e-300);
        EXPECT_NEAR(rows.dr_db[c][i], one.dr_db[c], 1e-13 * std::abs(one.dr_db[c]) + 1e-300);
      }
      EXPECT_NEAR(rows.e_per_scale[i], one.e_per_scale, 1e-13 * one.e_per_scale);
    }
  });
  EXPECT_EQ(calls, (300 + kRowBatch - 1) / kRowBatch);
}

TEST(HandheldFit, NormalEquationsBlockGivesThePerSampleBlocksSolution) {
  std::mt19937_64 rng(21);
  struct Case {
    Shape shape;
    bool dip;
    Loss loss;
    double prior;
  };
  for (const Case& c :
       {Case{Shape::kGeneral, true, Loss::kCauchy, 0.0}, Case{Shape::kGeneral, true, Loss::kHuber, 0.0},
        Case{Shape::kSymmetric, false, Loss::kCauchy, 0.0}, Case{Shape::kGeneral, true, Loss::kNone, 0.0},
        Case{Shape::kGeneral, true, Loss::kCauchy, 0.05}, Case{Shape::kScalar, false, Loss::kCauchy, 0.0}}) {
    Mat3 L;
    Vec3 b;
    double I;
    // (the sphere's case on a sphere: on an ellipsoid most readings would be outliers to it)
    const std::vector<FitSample> samples =
        simulated_samples(rng, 400, &L, &b, &I, c.shape == Shape::kScalar ? 0.0 : 0.1);
    MlProblem pr;
    pr.shape = c.shape;
    pr.dip = c.dip;
    pr.loss = c.loss;
    pr.mag_sigma_lsb = 2.0;
    pr.dip_sigma = 1e-3;
    pr.shape_prior = c.prior;
    pr.prior_radius = 2500.0;
    MlSolution start;
    start.L = L + random_matrix(rng, 2e-6, 0.0) - Mat3::Identity() * 2e-6 + 1e-5 * Mat3::Ones() / 3.0;
    start.b = b + Vec3(15.0, -10.0, 5.0);
    start.I = I + 0.02;
    if (c.shape == Shape::kScalar) start.L = Mat3::Identity() * L.trace() / 3.0;
    // Both solved far past the method's tolerance (HH4), so that the two formulations' optima are compared.
    pr.cost_tolerance = 1e-12;
    const MlSolution fast = solve_ml(pr, samples, start);
    MlProblem ref_pr = pr;
    ref_pr.per_sample_blocks = true;
    const MlSolution ref = solve_ml(ref_pr, samples, start);
    const std::string what = std::string(to_string(c.loss)) + " shape " + std::to_string(int(c.shape)) +
                             (c.dip ? " dip" : "") + (c.prior > 0 ? " prior" : "");
    ASSERT_TRUE(ref.converged) << what << " " << ref.termination;
    ASSERT_TRUE(fast.converged) << what << " " << fast.termination;
    // HH10b: Newton's curvature inside the loss's knee converges in no more steps than the Corrector's.
    EXPECT_LE(fast.iterations, ref.iterations) << what;
    EXPECT_LT((fast.L - ref.L).norm(), 1e-9 * ref.L.norm()) << what;
    EXPECT_LT((fast.b - ref.b).norm(), 2e-6) << what;  // LSB (Ceres's parameter tolerance, 1e-9 of |x|)
    EXPECT_NEAR(fast.I, ref.I, 1e-10) << what;
    EXPECT_NEAR(fast.chi2_dof, ref.chi2_dof, 1e-9 * ref.chi2_dof) << what;
    EXPECT_EQ(fast.downweighted, ref.downweighted) << what;
    ASSERT_EQ(fast.covariance_ok, ref.covariance_ok) << what;
    for (int i = 0; i < 13; ++i)
      for (int j = 0; j < 13; ++j)
        EXPECT_NEAR(fast.covariance(i, j), ref.covariance(i, j),
                    1e-6 * std::sqrt(ref.covariance(i, i) * ref.covariance(j, j)) + 1e-300)
            << what << " " << i << "," << j;
    // The covariance only (no solve) at the same point.
    pr.max_iterations = 0;
    ref_pr.max_iterations = 0;
    const MlSolution c0 = solve_ml(pr, samples, ref), c1 = solve_ml(ref_pr, samples, ref);
    EXPECT_NEAR(c0.chi2_dof, c1.chi2_dof, 1e-10 * c1.chi2_dof) << what;
    EXPECT_LT((c0.covariance - c1.covariance).norm(), 1e-8 * c1.covariance.norm()) << what;
  }
}

/// HH10b: Newton's weights lower H, so g^T H^-1 g can exceed the cost where the start's misfit is systematic
/// and inside the loss's knee; the block must still give Ceres the cost itself (its GN model cannot fall
/// below zero), here checked as Ceres's cost at the start against one block per residual's.
TEST(HandheldFit, NormalEquationsBlockKeepsTheCostWhereNewtonWouldOvershoot) {
  std::mt19937_64 rng(13);
  for (const double misfit : {1.0, 2.0, 3.0}) {  // the start's offset error in sigma
    Mat3 L;
    Vec3 b;
    double I;
    std::vector<FitSample> samples = simulated_samples(rng, 600, &L, &b, &I);
    MlProblem pr;
    pr.shape = Shape::kSymmetric;
    pr.loss = Loss::kCauchy;
    pr.mag_sigma_lsb = 6.0;     // three times the noise: the misfit dominates
    pr.cost_tolerance = 1e-12;  // (the optima compared)
    const Eigen::JacobiSVD<Mat3> svd(L, Eigen::ComputeFullU | Eigen::ComputeFullV);
    MlSolution start;
    start.L = svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
    start.b = b + misfit * pr.mag_sigma_lsb * Vec3(1.0, 0.0, 0.0);
    const MlSolution fast = solve_ml(pr, samples, start);
    MlProblem ref_pr = pr;
    ref_pr.per_sample_blocks = true;
    const MlSolution ref = solve_ml(ref_pr, samples, start);
    ASSERT_TRUE(fast.converged && ref.converged) << misfit;
    EXPECT_NEAR(fast.initial_cost, ref.initial_cost, 1e-9 * ref.initial_cost) << misfit << " sigma";
    EXPECT_LT((fast.b - ref.b).norm(), 2e-6) << misfit << " sigma";  // LSB
  }
}

/// HH4's stopping rule: a step that would lower the cost by less than 5e-5 ends the solve, which then stands
/// within about 0.01 (at most 0.02) standard errors of the optimum (here: of the same problem solved to
/// 1e-12), from starts near and far, with and without the dip and with Cauchy's and Huber's loss.
TEST(HandheldFit, DefaultToleranceStopsWithinAHundredthOfAStandardError) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 6; ++trial) {
    Mat3 L;
    Vec3 b;
    double I;
    const std::vector<FitSample> samples = simulated_samples(rng, trial < 3 ? 400 : 3000, &L, &b, &I);
    MlProblem pr;
    pr.shape = trial % 3 == 2 ? Shape::kSymmetric : Shape::kGeneral;
    pr.dip = pr.shape == Shape::kGeneral;
    pr.loss = trial == 1 ? Loss::kHuber : Loss::kCauchy;
    pr.mag_sigma_lsb = 2.0;
    pr.dip_sigma = 1e-3;
    MlSolution start;
    const double far = trial % 2 ? 1.0 : 0.1;  // 15 or 1.5 LSB, about 1e-3 or 1e-4 of L
    start.L = L + far * (random_matrix(rng, 2e-6, 0.0) - Mat3::Identity() * 2e-6 + 1e-5 * Mat3::Ones() / 3.0);
    start.b = b + far * Vec3(15.0, -10.0, 5.0);
    start.I = I + far * 0.02;
    const MlSolution fast = solve_ml(pr, samples, start);
    MlProblem tight = pr;
    tight.cost_tolerance = 1e-12;
    const MlSolution best = solve_ml(tight, samples, start);
    ASSERT_TRUE(fast.converged && best.converged) << trial;
    ASSERT_TRUE(best.covariance_ok) << trial;
    Eigen::VectorXd dx(13);
    for (int i = 0; i < 9; ++i) dx[i] = fast.L(i / 3, i % 3) - best.L(i / 3, i % 3);
    dx.segment<3>(9) = fast.b - best.b;
    dx[12] = fast.I - best.I;
    double worst = 0.0;
    for (int i = 0; i < 13; ++i)
      if (best.covariance(i, i) > 0)
        worst = std::max(worst, std::abs(dx[i]) / std::sqrt(best.covariance(i, i)));
    // sqrt(2 * 5e-5) = 0.01 in the metric of the cost's curvature; the covariance is the Corrector's (HH4),
    // whose curvature is a little larger, hence the bound 0.02.
    EXPECT_LT(worst, 0.02) << "trial " << trial << ": " << fast.iterations << " iterations against "
                           << best.iterations;
    EXPECT_LE(fast.iterations, best.iterations) << trial;
  }
}

TEST(HandheldFit, AlignmentRotationMatchesPerSampleBlocks) {
  std::mt19937_64 rng(8);
  Mat3 L;
  Vec3 b;
  double I;
  const std::vector<FitSample> samples = simulated_samples(rng, 500, &L, &b, &I);
  // The shape held as the symmetric part of L: the rotation left to find.
  const Eigen::JacobiSVD<Mat3> svd(L, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3 S = svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
  double I_fast = 0.8, I_ref = 0.8;
  const Mat3 U_fast = align_rotation(samples, S, b, &I_fast);
  const Mat3 U_ref = align_rotation(samples, S, b, &I_ref, true);
  EXPECT_LT((U_fast - U_ref).norm(), 1e-8);
  EXPECT_NEAR(I_fast, I_ref, 1e-9);
  EXPECT_GT(Eigen::AngleAxisd(U_fast).angle(), 1e-3);  // there was a rotation to find
}

TEST(HandheldFit, CoverageCellOfTheCubeMapIsTheNearestOfAll) {
  const std::vector<Vec3>& c = coverage_cell_centres();
  ASSERT_EQ(c.size(), 80u);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto brute = [&c](const Vec3& v) {
    int best = 0;
    double best_dot = -2.0;
    for (std::size_t i = 0; i < c.size(); ++i)
      if (const double d = c[i].dot(v); d > best_dot) best_dot = d, best = int(i);
    return best;
  };
  std::vector<Vec3> probes;
  for (int k = 0; k < 200000; ++k) probes.push_back(random_unit(rng));
  // Near the cube map's bin edges and the cells' boundaries (midpoints between centres), and the axes.
  for (int k = 0; k < 20000; ++k) {
    Vec3 v(1.0, std::round(8 * u(rng)) / 8.0 + 1e-12 * u(rng), u(rng));
    for (int p = 0; p < k % 3; ++p) v = Vec3(v.z(), v.x(), v.y());
    probes.push_back((k % 2 ? -v : v).normalized());
  }
  for (std::size_t i = 0; i < c.size(); ++i)
    for (std::size_t j = i + 1; j < c.size(); ++j)
      if (c[i].dot(c[j]) > -0.5) probes.push_back((c[i] + c[j]).normalized());
  for (int k = 0; k < 3; ++k) probes.push_back(Vec3::Unit(k)), probes.push_back(-Vec3::Unit(k));
  int wrong = 0;
  for (const Vec3& v : probes)
    if (coverage_cell(v) != brute(v)) {
      ++wrong;
      if (wrong < 5)
        ADD_FAILURE() << v.transpose() << " cube " << coverage_cell(v) << " brute " << brute(v) << " dots "
                      << c[std::size_t(coverage_cell(v))].dot(v) - c[std::size_t(brute(v))].dot(v);
    }
  EXPECT_EQ(wrong, 0) << "of " << probes.size();
}

/// HH14: a log of a smooth motion at 100 Hz whose magnetometer is late by 23 ms, early by 41 ms or on time,
/// with noise on both sensors: the lag found is within two steps of the grid (an eighth of the sampling
/// interval) of it (measured: 1.5 ms off at -41 ms, 2.5 ms at 0; interpolating between two readings averages
/// their noise, which lowers the spread by as much as a grid step of the motion does), and where there is a
/// lag its spread is below half the unshifted one.
TEST(HandheldLag, FindsTheMagnetometersDelayWithinTheGrid) {
  std::mt19937_64 rng(17);
  std::normal_distribution<double> g;
  const double step = 0.01, grid = step / 8.0;
  const Vec3 H(std::cos(1.0), 0.0, std::sin(1.0));
  auto attitude = [](double t) {  // R_l_b: yaw, pitch, roll varying smoothly
    return Mat3(Eigen::AngleAxisd(1.3 * t, Vec3::UnitZ()) *
                Eigen::AngleAxisd(0.5 * std::sin(0.7 * t), Vec3::UnitY()) *
                Eigen::AngleAxisd(0.4 * std::sin(1.1 * t + 0.3), Vec3::UnitX()));
  };
  for (const double delay : {0.023, -0.041, 0.0}) {
    std::vector<double> t;
    std::vector<Vec3> h, down;
    for (int k = 0; k < 3000; ++k) {
      t.push_back(k * step);
      h.push_back(attitude(t.back() - delay).transpose() * H + 2e-3 * Vec3(g(rng), g(rng), g(rng)));
      down.push_back((attitude(t.back()).transpose() * Vec3::UnitZ() + 2e-3 * Vec3(g(rng), g(rng), g(rng)))
                         .normalized());
    }
    const std::optional<LagEstimate> lag = estimate_lag(t, h, down);
    ASSERT_TRUE(lag.has_value()) << delay;
    EXPECT_NEAR(lag->lag_s, delay, 2 * grid) << delay;
    EXPECT_EQ(lag->readings, 2999) << delay;  // (the last has no reading after it to interpolate)
    if (delay != 0.0) {
      EXPECT_LT(lag->angle_std_deg, 0.5 * lag->angle_std_at_zero_deg) << delay;
    }
  }
}

}  // namespace
}  // namespace compasscal::handheld_detail
