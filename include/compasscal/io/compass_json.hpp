#pragma once
// The compass file (docs/formats.md): JSON with "format": "compasscal/1". The same schema describes a
// simulated compass's truth and a calibration result; unknown keys are ignored when reading.

#include "compasscal/core/model.hpp"

#include <string>
#include <vector>

namespace compasscal::io {

inline constexpr const char* kCompassFormat = "compasscal/1";

/// Parses a compass file's text. Throws InputError naming the JSON path of the problem. Keys the schema does
/// not know are ignored (files may carry more), but each is named in `warnings` when given ("FILE:
/// platform.mount: unknown key, ignored"), since a misspelt key would otherwise silently take its default.
Compass compass_from_json(const std::string& text, const std::string& source,
                          std::vector<std::string>* warnings = nullptr);
/// Reads a compass file, or a built-in compass when `path_or_name` names one ("paper", "high-dip", "rough").
Compass read_compass(const std::string& path_or_name, std::vector<std::string>* warnings = nullptr);

/// The compass as a JSON object (pretty-printed). `extra_json` is a JSON object whose keys are added.
std::string compass_to_json(const Compass& compass, const std::string& extra_json = "{}");

}  // namespace compasscal::io
