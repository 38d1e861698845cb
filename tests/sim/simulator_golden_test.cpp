// The seeded simulator against a golden file: a silent change to the models, the random stream or the file
// format shows here (house style 6). Regenerate tests/data/golden_session_paper_seed42.csv only for an
// intended change, and say so in the commit.
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include "support/cli.hpp"

namespace compasscal {
namespace {

TEST(SimulatorGolden, SeededSessionMatchesTheGoldenFile) {
  Plan p;
  for (const auto& pos : default_plan().positions)
    if (pos.phase == kPhaseAccel) p.positions.push_back(pos);
  p.positions.push_back({99, "tilted", Vec3(-35.5, 48.25, 301.75)});
  Session s = simulate(paper_compass(), p, {2, 42});
  s.metadata.erase("generator");
  const std::string golden_path =
      std::string(COMPASSCAL_SOURCE_DIR) + "/tests/data/golden_session_paper_seed42.csv";
  std::string golden = test::slurp(golden_path);
  // The file's first two lines are its own comment.
  golden = golden.substr(golden.find('\n', golden.find('\n') + 1) + 1);
  EXPECT_EQ(io::session_to_csv(s), golden);
}

}  // namespace
}  // namespace compasscal
