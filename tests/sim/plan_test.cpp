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
  PlanOptions o;
  o.sweep_step_deg = 20.0;
  o.eval_step_deg = 1.0;
  EXPECT_TRUE(o.validate(nullptr));
}

}  // namespace
}  // namespace compasscal
