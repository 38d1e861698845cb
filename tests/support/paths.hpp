#pragma once
// Where the tests find the source tree and the tool. The paths are compiled into one generated source of the
// test program (test_paths.cpp in the build tree, tests/CMakeLists.txt), not into every test's command line,
// so that the other test sources compile to the same objects in any checkout: a compiler cache shares them
// between clones (CCACHE_BASEDIR, docs/development.md).

namespace compasscal::test {
extern const char* const kSourceDir;  ///< the source tree (the repository's root)
extern const char* const kCliPath;    ///< the compasscal tool; empty when the tool is not built
}  // namespace compasscal::test

#define COMPASSCAL_SOURCE_DIR (::compasscal::test::kSourceDir)
#define COMPASSCAL_CLI (::compasscal::test::kCliPath)
