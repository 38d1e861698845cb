#pragma once
// The evaluation's JSON (the shape `compasscal evaluate --json` prints, docs/formats.md) and its readable
// table.

#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"

#include <string>

namespace compasscal::io {

/// {"stages": [...], "attitudes": [...], "overall": {...}, "deviation_card": {...}, "error_budget": {...}}.
std::string evaluation_to_json(const Evaluation& ev, const ErrorBudget* budget);

/// The separation table (paper Figs. 5 and 6), pitch and roll errors, the deviation card and the budget.
std::string evaluation_table(const Evaluation& ev, const ErrorBudget* budget);

}  // namespace compasscal::io
