// libFuzzer harness: the command line's option parsing and checks (apps/compasscal, CLI11). The input is
// the arguments separated by NUL bytes; they are parsed with every subcommand's callback removed, so that
// parsing and the option checks run, and nothing is computed or written. Any input either parses or
// throws a CLI::Error (what the tool reports with exit 2).
#include "commands.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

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
  CLI::App app{"fuzz"};
  compasscal::cli::add_commands(app);
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    sub->callback(std::function<void()>());
  try {
    app.parse(int(argv.size()), argv.data());
  } catch (const CLI::Error&) {
  }
  return 0;
}
