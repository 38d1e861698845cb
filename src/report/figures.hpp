#pragma once
// The report's figures (SVG plots), each with the CSV of its data:
//   Figure 1, the response of each sensor axis against its true field component (paper Fig. 3, eq. 8);
//   Figure 2, the level heading error at each stage of correction (paper Fig. 5);
//   Figure 3, the heading error at each attitude (paper Fig. 6);
//   Figure 4, the pitch and roll errors (paper Fig. 4);
//   Figure 5, the deviation card of the corrected compass.

#include "report_context.hpp"

#include <string>
#include <vector>

namespace compasscal::report::detail {

/// A figure's markup and its data file.
struct FigureFiles {
  std::string html;
  std::string csv_name, csv;
};

/// The five figures, in the order of kReportFigureNames.
std::vector<FigureFiles> make_figures(const Context& c);

}  // namespace compasscal::report::detail
