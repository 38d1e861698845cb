#include "compasscal/calibration/response.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/io/files.hpp"

#include "support/paths.hpp"
#include "support/validation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace compasscal {
namespace {

/// Table 2 of the paper as (outputs, true components), read from tests/data/paper_table2.csv.
void read_table2(Eigen::MatrixX3d& out, Eigen::MatrixX3d& truth) {
  const std::string path = std::string(COMPASSCAL_SOURCE_DIR) + "/tests/data/paper_table2.csv";
  const io::CsvTable t = io::parse_csv(io::read_text(path), path);
  const char* names[] = {"out_x", "out_y", "out_z", "true_x", "true_y", "true_z"};
  const Eigen::Index n = Eigen::Index(t.rows.size());
  out.resize(n, 3);
  truth.resize(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int j = 0; j < 3; ++j) {
      out(i, j) = io::parse_number(t, std::size_t(i), t.column(names[j]));
      truth(i, j) = io::parse_number(t, std::size_t(i), t.column(names[3 + j]));
    }
}

TEST(ResponseFitPaper, Table2GivesTable3ToThePrintedDigits) {
  Eigen::MatrixX3d out, truth;
  read_table2(out, truth);
  ASSERT_EQ(out.rows(), 12);
  const ResponseFitResult r = fit_response(out, truth);
  ASSERT_TRUE(r.ok) << r.message;
  for (int i = 0; i < 3; ++i) {
    const std::string axis = std::string(1, char('x' + i));
    test::validation_figure("paper.table3.k_" + axis, r.axes[std::size_t(i)].slope, 4);
    test::validation_figure("paper.table3.b_" + axis, r.axes[std::size_t(i)].intercept, 4);
    test::validation_figure("paper.table3.residual_std_" + axis, r.axes[std::size_t(i)].residual_std, 2);
  }
  // Table 3; tolerance: half a unit in the last printed digit.
  EXPECT_NEAR(r.axes[0].slope, 3269.025, 0.5e-3);
  EXPECT_NEAR(r.axes[1].slope, 3164.3724, 0.5e-4);
  EXPECT_NEAR(r.axes[2].slope, 3201.5393, 0.5e-4);
  EXPECT_NEAR(r.axes[0].intercept, 423.2436, 0.5e-4);
  EXPECT_NEAR(r.axes[1].intercept, -480.5164, 0.5e-4);
  EXPECT_NEAR(r.axes[2].intercept, 301.2213, 0.5e-4);
  // docs/paper-figures.md: the residual standard deviations are about 1.8, 4.9 and 0.8 LSB; printed here
  // to two decimals (measured 1.80, 4.89, 0.80), held to half a unit of the first.
  constexpr double kHalfFirstDecimal = 0.05;
  EXPECT_NEAR(r.axes[0].residual_std, 1.8, kHalfFirstDecimal);
  EXPECT_NEAR(r.axes[1].residual_std, 4.9, kHalfFirstDecimal);
  EXPECT_NEAR(r.axes[2].residual_std, 0.8, kHalfFirstDecimal);
  for (const LinearFit& f : r.axes) {
    EXPECT_EQ(f.n, 12);
    EXPECT_GT(f.slope_std, 0.0);
    EXPECT_GT(f.intercept_std, 0.0);
  }
}

TEST(FitLine, ExactLineIsRecovered) {
  const std::vector<double> x = {-0.7, -0.2, 0.1, 0.4, 0.9};
  std::vector<double> y;
  for (double v : x) y.push_back(3200.0 * v - 480.5);
  const LinearFitResult r = fit_line(x, y);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_NEAR(r.fit.slope, 3200.0, 1e-10);
  EXPECT_NEAR(r.fit.intercept, -480.5, 1e-10);
  EXPECT_LT(r.fit.residual_std, 1e-10);
  EXPECT_EQ(r.fit.n, 5);
}

TEST(FitLine, CentredFormSurvivesALargeOffsetInX) {
  // x = 1e6 + 0.1 i: the raw normal equations (sum x^2 ~ 1e13 beside Sxx ~ 1) would lose every digit.
  std::vector<double> x, y;
  for (int i = 0; i < 20; ++i) {
    x.push_back(1e6 + 0.1 * i);
    y.push_back(3.0 * (0.1 * i) + 7.0 + (i % 2 ? 1e-3 : -1e-3));
  }
  const LinearFitResult r = fit_line(x, y);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_NEAR(r.fit.slope, 3.0, 1e-3);
  EXPECT_NEAR(r.fit.intercept + r.fit.slope * 1e6, 7.0, 1e-2);  // the line at x = 1e6
  EXPECT_NEAR(r.fit.residual_std, 1e-3, 1e-4);
}

TEST(FitLine, StandardErrorsMatchTheSpreadOverManySeeds) {
  // y = k x + b + N(0, sigma^2) at fixed x; over many seeds the spread of the estimates must match the mean
  // reported standard error (to 20 %), and the mean residual_std^2 must match sigma^2.
  const double k = 3164.0, b = -480.0, sigma = 4.9;
  std::vector<double> x;
  for (int i = 0; i < 12; ++i) x.push_back(0.2 + 0.6 * std::cos(2.0 * 3.141592653589793 * i / 12.0));
  const int kSeeds = 2000;
  double sum_k = 0, sum_k2 = 0, sum_b = 0, sum_b2 = 0, sum_sk2 = 0, sum_sb2 = 0, sum_s2 = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    std::mt19937_64 rng{std::uint64_t(seed)};
    std::normal_distribution<double> noise(0.0, sigma);
    std::vector<double> y;
    for (double v : x) y.push_back(k * v + b + noise(rng));
    const LinearFitResult r = fit_line(x, y);
    ASSERT_TRUE(r.ok) << r.message;
    sum_k += r.fit.slope;
    sum_k2 += r.fit.slope * r.fit.slope;
    sum_b += r.fit.intercept;
    sum_b2 += r.fit.intercept * r.fit.intercept;
    sum_sk2 += r.fit.slope_std * r.fit.slope_std;
    sum_sb2 += r.fit.intercept_std * r.fit.intercept_std;
    sum_s2 += r.fit.residual_std * r.fit.residual_std;
  }
  const double mean_k = sum_k / kSeeds, mean_b = sum_b / kSeeds;
  const double spread_k = std::sqrt(sum_k2 / kSeeds - mean_k * mean_k);
  const double spread_b = std::sqrt(sum_b2 / kSeeds - mean_b * mean_b);
  const double reported_k = std::sqrt(sum_sk2 / kSeeds), reported_b = std::sqrt(sum_sb2 / kSeeds);
  EXPECT_NEAR(mean_k, k, 4.0 * spread_k / std::sqrt(double(kSeeds)));
  EXPECT_NEAR(mean_b, b, 4.0 * spread_b / std::sqrt(double(kSeeds)));
  EXPECT_NEAR(spread_k / reported_k, 1.0, 0.2);
  EXPECT_NEAR(spread_b / reported_b, 1.0, 0.2);
  EXPECT_NEAR(std::sqrt(sum_s2 / kSeeds) / sigma, 1.0, 0.05);
}

TEST(FitLineRefuses, FewerThanThreePoints) {
  const std::vector<double> x = {0.1, 0.5}, y = {1.0, 2.0};
  const LinearFitResult r = fit_line(x, y);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("at least 3"), std::string::npos) << r.message;
  EXPECT_FALSE(fit_line(std::vector<double>{}, std::vector<double>{}).ok);
}

TEST(FitLineRefuses, ConstantX) {
  const std::vector<double> x(6, 0.37), y = {1, 2, 3, 4, 5, 6};
  const LinearFitResult r = fit_line(x, y);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("no spread"), std::string::npos) << r.message;
  // Equal to rounding only: still no spread.
  const std::vector<double> x2 = {1e3, std::nextafter(1e3, 2e3), std::nextafter(1e3, 0.0), 1e3};
  EXPECT_FALSE(fit_line(x2, std::vector<double>{1, 2, 3, 4}).ok);
}

TEST(FitLineRefuses, NonFiniteOrMismatchedInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(fit_line(std::vector<double>{0, 1, nan}, std::vector<double>{0, 1, 2}).ok);
  const LinearFitResult r = fit_line(std::vector<double>{0, 1, 2}, std::vector<double>{0, inf, 2});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("point 2"), std::string::npos) << r.message;
  EXPECT_FALSE(fit_line(std::vector<double>{0, 1, 2}, std::vector<double>{0, 1}).ok);
}

TEST(FitResponseRefuses, MessageNamesTheAxis) {
  Eigen::MatrixX3d out, truth;
  read_table2(out, truth);
  truth.col(2).setConstant(0.5);  // a vertical sensor axis in a level z_p sweep sees a constant field
  const ResponseFitResult r = fit_response(out, truth);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.message.rfind("axis z:", 0), 0u) << r.message;
  EXPECT_FALSE(fit_response(out.topRows(2), truth.topRows(2)).ok);
  EXPECT_FALSE(fit_response(out, truth.topRows(5)).ok);
}

}  // namespace
}  // namespace compasscal
