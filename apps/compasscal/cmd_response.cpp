#include "commands.hpp"

#include "compasscal/calibration/response.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <memory>

namespace compasscal::cli {

namespace {

constexpr const char* kOut[] = {"out_x", "out_y", "out_z"};
constexpr const char* kTrue[] = {"true_x", "true_y", "true_z"};

}  // namespace

void add_response(CLI::App& app) {
  struct Opts {
    std::string input;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "response", "Fit each sensor axis's averaged output against the true field component (paper eq. 8)");
  sub->add_option(
         "input", o->input,
         "CSV with columns out_x,out_y,out_z (LSB) and true_x,true_y,true_z (field units), one row per "
         "position, or - for standard input")
      ->required();
  sub->add_flag("--json", o->json, "Print the fit as JSON instead of a table");
  sub->callback([o] {
    const std::string source = io::display_name(o->input);
    const io::CsvTable t = io::parse_csv(io::read_text(o->input), source);
    int c_out[3], c_true[3];
    for (int j = 0; j < 3; ++j) {
      for (auto [c, name] : {std::pair{&c_out[j], kOut[j]}, std::pair{&c_true[j], kTrue[j]}}) {
        *c = t.column(name);
        if (*c < 0)
          throw io::InputError::at_line(source, t.lines.empty() ? 0 : t.lines.front() - 1,
                                        fmt::format("missing column '{}' (a response file has out_x, out_y, "
                                                    "out_z, true_x, true_y and true_z)",
                                                    name));
      }
    }
    if (t.rows.empty()) throw io::InputError::at_line(source, 0, "no rows (only a header)");
    const Eigen::Index n = Eigen::Index(t.rows.size());
    Eigen::MatrixX3d out(n, 3), truth(n, 3);
    for (Eigen::Index i = 0; i < n; ++i)
      for (int j = 0; j < 3; ++j) {
        out(i, j) = io::parse_number(t, std::size_t(i), c_out[j]);
        truth(i, j) = io::parse_number(t, std::size_t(i), c_true[j]);
      }
    const ResponseFitResult r = fit_response(out, truth);
    if (!r.ok) throw CommandFailure(fmt::format("response: {}: cannot fit: {}", source, r.message));
    if (o->json) {
      nlohmann::ordered_json axes = nlohmann::ordered_json::array();
      for (const LinearFit& f : r.axes)
        axes.push_back(nlohmann::ordered_json{{"sensitivity", f.slope},
                                              {"bias", f.intercept},
                                              {"residual_std", f.residual_std},
                                              {"sensitivity_std", f.slope_std},
                                              {"bias_std", f.intercept_std},
                                              {"n", f.n}});
      fmt::print("{}\n", nlohmann::ordered_json{{"axes", axes}}.dump(2));
      return;
    }
    fmt::print(
        "linear response per sensor axis (paper eq. 8): out = sensitivity * true + bias, {} positions\n", n);
    fmt::print("{:<5}{:>14}{:>12}{:>15}{:>18}{:>12}\n", "axis", "sensitivity", "bias", "residual_std",
               "sensitivity_std", "bias_std");
    fmt::print("{:<5}{:>14}{:>12}{:>15}{:>18}{:>12}\n", "", "LSB/unit", "LSB", "LSB", "LSB/unit", "LSB");
    for (int j = 0; j < 3; ++j) {
      const LinearFit& f = r.axes[std::size_t(j)];
      fmt::print("{:<5}{:>14.4f}{:>12.4f}{:>15.4f}{:>18.4f}{:>12.4f}\n", "xyz"[j], f.slope, f.intercept,
                 f.residual_std, f.slope_std, f.intercept_std);
    }
  });
}

}  // namespace compasscal::cli
