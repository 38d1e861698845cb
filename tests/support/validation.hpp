#pragma once
// Figures for docs/validation.md. A test prints `VALIDATION <key> <value>` on a line of its own;
// scripts/validation.sh runs the tests that docs/validation.md.in names, and puts each value where the
// template says {{key}}. A key is lower case, words joined by dots, dashes or underscores
// (`joint.paper.default.ratio_es`); the value is printed as the document shows it.
#include <cstdio>
#include <string>

namespace compasscal::test {

/// Prints one figure for docs/validation.md, with `decimals` digits after the point.
inline void validation_figure(const std::string& key, double value, int decimals) {
  std::printf("VALIDATION %s %.*f\n", key.c_str(), decimals, value);
}

}  // namespace compasscal::test
