// PlanOptions::validate: steps that would overflow a count or ask for billions of positions are refused.

#include "compasscal/sim/plan.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace compasscal {
namespace {

TEST(PlanOptions, TinyHugeAndNonFiniteStepsAreRefused) {
  for (double step :
       std::initializer_list<double>{1e-17, 1e-16, 1e-300, 0.0, -10.0, NAN, INFINITY, 7.0, 11.0}) {
    PlanOptions o;
    o.sweep_step_deg = step;
    std::string error;
    EXPECT_FALSE(o.validate(&error)) << step;
    EXPECT_FALSE(error.empty());
  }
  for (double step : std::initializer_list<double>{1e-16, 0.5, NAN}) {
    PlanOptions o;
    o.eval_step_deg = step;
    EXPECT_FALSE(o.validate(nullptr)) << step;
  }
  PlanOptions o = one_mounting_protocol();
  o.sweep_step_deg = 20.0;  // 60 positions in mounting 0, the most it may have
  o.eval_step_deg = 1.0;
  EXPECT_TRUE(o.validate(nullptr));
  // With the default's 48 positions in the other mountings that is 108, more than 90.
  PlanOptions d;
  d.sweep_step_deg = 20.0;
  std::string error;
  EXPECT_FALSE(d.validate(&error));
  EXPECT_NE(error.find("108 calibration positions"), std::string::npos) << error;
}

}  // namespace
}  // namespace compasscal
