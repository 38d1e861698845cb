#include "report_context.hpp"

#include "html_format.hpp"

#include "compasscal/core/phases.hpp"

#include <algorithm>

namespace compasscal::report::detail {

namespace {

std::vector<AttitudeSeries> attitude_series(const Evaluation& ev) {
  std::vector<AttitudeSeries> out;
  for (const AttitudeGroup& a : ev.attitudes) out.push_back({a.pitch_deg, a.roll_deg, {}});
  for (const EvaluatedPosition& e : ev.positions) out[e.attitude].positions.push_back(&e);
  for (auto& a : out)
    std::stable_sort(a.positions.begin(), a.positions.end(),
                     [](const EvaluatedPosition* p, const EvaluatedPosition* q) {
                       return p->heading_ref_deg < q->heading_ref_deg;
                     });
  return out;
}

std::string describe_reference(const Context& c) {
  if (c.ev.against_truth)
    return fmt::format(
        "the simulated truth{}: the true attitude of the case (the truth's platform chain) and the "
        "true field (D = {}\u00b0)",
        c.in.truth_source.empty() ? "" : " (" + esc(c.in.truth_source) + ")",
        c.truth ? fixed(c.truth->field.declination_deg, kDegDecimals) : std::string(kDash));
  return fmt::format(
      "the platform: heading enc<sub>z</sub> \u2212 D with the calibrated D = {}\u00b0, pitch "
      "enc<sub>y</sub>, roll enc<sub>x</sub> (in general the Euler angles of the calibration's "
      "platform "
      "chain: a pitch encoder beyond 90\u00b0 is the same attitude turned by 180\u00b0 in roll and "
      "yaw)",
      fixed(c.cal.field.declination_deg, kDegDecimals));
}

}  // namespace

Context::Context(const ReportInput& input, const std::string& file_stem)
    : in(input),
      cal(*input.cal),
      session(*input.session),
      ev(*input.evaluation),
      truth(input.truth),
      stem(file_stem),
      file(calibration_view(input.record)) {
  unit = cal.field.unit.empty() ? "field unit" : cal.field.unit;
  groups = group_by_position(session);
  for (const auto& g : groups) session_has_eval |= g.phase == kPhaseEval;
  attitudes = attitude_series(ev);
  for (std::size_t k = 0; k < ev.attitudes.size(); ++k)
    if (ev.attitudes[k].is_level()) level = &attitudes[k], level_group = &ev.attitudes[k];
  reference_html = describe_reference(*this);
}

}  // namespace compasscal::report::detail
