// The seeded simulator against a golden file: a silent change to the models, the random stream or the file
// format shows here. Regenerate tests/data/golden_session_paper_seed42.csv only for an intended change, and
// say so in the commit: COMPASSCAL_REGENERATE_GOLDEN=1 bin/compasscal_tests --gtest_filter='SimulatorGolden*'
// rewrites it and then fails, saying so: regenerating is a tool, not a test, and the new file passes only
// once it has been reviewed (git diff) and the test is run again without the variable. The noise is the
// simulator's own Box-Muller transform of std::mt19937_64 (src/sim/simulator.cpp), both fixed by the
// standard, so the file does not depend on the standard library's std::normal_distribution.
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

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
  if (std::getenv("COMPASSCAL_REGENERATE_GOLDEN")) {
    std::ofstream out(golden_path, std::ios::binary);
    out << "# Golden session: compasscal::simulate(paper_compass(), the accel phase of default_plan() plus "
           "one "
           "tilted position,\n# {2 repeats, seed 42}), without the generator line. Regenerate only for an "
           "intended change of the simulator.\n"
        << io::session_to_csv(s);
    out.close();
    ASSERT_TRUE(out) << "could not write " << golden_path;
    FAIL() << "COMPASSCAL_REGENERATE_GOLDEN is set: " << golden_path
           << " was regenerated, not checked. Review it (git diff tests/data), commit it with the reason for "
              "the change, and run this test again without the variable.";
  }
  std::string golden = test::slurp(golden_path);
  // The file's first two lines are its own comment.
  golden = golden.substr(golden.find('\n', golden.find('\n') + 1) + 1);
  EXPECT_EQ(io::session_to_csv(s), golden);
}

}  // namespace
}  // namespace compasscal
