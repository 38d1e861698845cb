// ellipsoid-ml's refusal when its solve stops at the iteration limit says after how many iterations, from
// which start, and what to try (issue 16, defect 14).

#include "compasscal/calibration/handheld.hpp"
#include "compasscal/sim/handheld.hpp"

#include <gtest/gtest.h>

namespace compasscal {
namespace {

TEST(HandheldRefusal, NoConvergenceSaysAfterHowManyIterationsFromWhereAndWhatToTry) {
  Compass truth = paper_compass();
  truth.mag.soft_iron << 1.05, 0.03, 0.0, 0.03, 0.95, 0.02, 0.0, 0.02, 1.0;
  HandheldOptions ho;
  ho.samples = 300;
  ho.seed = 5;
  const Session s = simulate_handheld(truth, ho).session;
  HandheldCalibrationOptions o;
  o.model = HandheldModel::kEllipsoidMl;
  o.max_iterations = 1;
  const CalibrationResult r = HandheldCalibrator(o).calibrate(s);
  ASSERT_EQ(r.status, CalibrationStatus::kNotConverged) << r.message;
  EXPECT_NE(r.message.find("NO_CONVERGENCE after 1 of at most 1 iterations"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("started from the algebraic ellipsoid fit"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("try the ellipsoid or sphere method"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("% of the cells"), std::string::npos) << r.message;
}

}  // namespace
}  // namespace compasscal
