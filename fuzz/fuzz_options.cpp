// libFuzzer harness: the command line's option parsing and checks (apps/compasscal, CLI11). The input is
// the arguments separated by NUL bytes. They are parsed by the tool's own commands, and the run stops once
// parsing, the option checks and the requirements are done, before any subcommand's callback (which would
// compute and write): CLI11 calls the top-level app's pre_callback() first, which throws here. The
// callbacks themselves stay in place, as they own the storage the options write into (removing them, as this
// harness first did, freed that storage: a use-after-free on the first seed). Any input either parses or
// throws a CLI::Error (what the tool reports with exit 2).
#include "commands.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace {

struct Parsed {};  // thrown when parsing is complete

class ParseOnlyApp : public CLI::App {
 public:
  using CLI::App::App;
  void pre_callback() override { throw Parsed{}; }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> args{"compasscal"};
  std::string cur;
  for (std::size_t i = 0; i < size && args.size() < 64; ++i) {
    if (data[i] == 0) {
      args.push_back(cur);
      cur.clear();
    } else {
      cur += char(data[i]);
    }
  }
  if (args.size() < 64) args.push_back(cur);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  ParseOnlyApp app{"fuzz"};
  compasscal::cli::add_commands(app);
  try {
    app.parse(int(argv.size()), argv.data());
  } catch (const Parsed&) {
  } catch (const CLI::Error&) {
  }
  return 0;
}
