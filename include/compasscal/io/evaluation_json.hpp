#pragma once
// The evaluation's JSON (the shape `compasscal evaluate --json` prints, docs/formats.md) and its readable
// table.

#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/evaluation/reference.hpp"

#include <string>

namespace compasscal::io {

/// {"stages": [...], "attitudes": [...], "overall": {...}, "deviation_card": {...}, "error_budget": {...}}.
std::string evaluation_to_json(const Evaluation& ev, const ErrorBudget* budget);

/// The separation table (paper Figs. 5 and 6), pitch and roll errors, the deviation card and the budget.
std::string evaluation_table(const Evaluation& ev, const ErrorBudget* budget);

/// The evaluation against reference attitudes (`evaluate` on a session with reference attitudes):
/// {"reference": "attitudes", "tilt": ..., "offset": {...}, "attitudes": [...], "overall": {...},
/// "deviation_card": {...}, "points": [...]}.
std::string reference_evaluation_to_json(const ReferenceEvaluation& ev);
/// Its readable table: heading error by stage and band of tilt, the offset, the deviation card.
std::string reference_evaluation_table(const ReferenceEvaluation& ev);

}  // namespace compasscal::io
