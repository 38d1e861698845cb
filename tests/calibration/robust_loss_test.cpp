// The robust-loss module: its names, the Ceres loss it makes, and the IRLS weight, against Ceres's own.

#include "compasscal/calibration/robust_loss.hpp"
#include "calibration/loss_function.hpp"

#include <ceres/loss_function.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>

namespace compasscal {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(RobustLoss, NamesRoundTrip) {
  EXPECT_THAT(loss_names(), ElementsAre("huber", "cauchy", "none"));
  for (const std::string& name : loss_names()) {
    const std::optional<Loss> loss = loss_from_string(name);
    ASSERT_TRUE(loss.has_value()) << name;
    EXPECT_EQ(to_string(*loss), name);
  }
}

TEST(RobustLoss, AnUnknownNameIsRefusedListingTheNames) {
  std::string error;
  EXPECT_FALSE(loss_from_string("tukey", &error).has_value());
  EXPECT_EQ(error, "loss 'tukey' is not one of huber, cauchy, none");
  EXPECT_FALSE(loss_from_string("Huber").has_value());
}

TEST(RobustLoss, CeresLossAndWeightAreCeresOwn) {
  EXPECT_EQ(make_ceres_loss(Loss::kNone, 2.0), nullptr);
  for (const Loss kind : {Loss::kHuber, Loss::kCauchy})
    for (const double a : {0.5, 3.0}) {
      const std::unique_ptr<ceres::LossFunction> ceres_loss(make_ceres_loss(kind, a));
      ASSERT_NE(ceres_loss, nullptr);
      const std::unique_ptr<ceres::LossFunction> want_loss(
          kind == Loss::kHuber ? static_cast<ceres::LossFunction*>(new ceres::HuberLoss(a))
                               : new ceres::CauchyLoss(a));
      const RobustLoss loss = RobustLoss::named(kind, a);
      for (const double s : {0.0, 0.1, 0.25, 1.0, 9.0, 50.0}) {
        double got[3], want[3];
        ceres_loss->Evaluate(s, got);
        want_loss->Evaluate(s, want);
        for (int k = 0; k < 3; ++k) EXPECT_EQ(got[k], want[k]) << to_string(kind) << " s=" << s;
        EXPECT_DOUBLE_EQ(loss.weight(s), want[1]) << to_string(kind) << " s=" << s;
      }
    }
  EXPECT_EQ(RobustLoss::named(Loss::kNone, 1.0).weight(100.0), 1.0);
  // Huber's weight is 1 inside its knee and a / sqrt(s) beyond; Cauchy's 1 / (1 + s / a^2) everywhere.
  EXPECT_EQ(RobustLoss::named(Loss::kHuber, 2.0).weight(3.9), 1.0);
  EXPECT_DOUBLE_EQ(RobustLoss::named(Loss::kHuber, 2.0).weight(16.0), 0.5);
  EXPECT_DOUBLE_EQ(RobustLoss::named(Loss::kCauchy, 2.0).weight(4.0), 0.5);
}

}  // namespace
}  // namespace compasscal
