#pragma once
// JSON input as every reader of compasscal files takes it (private to the io layer): parsed with a cap on
// nesting depth and duplicate keys refused, with messages that never quote a whole value.

#include <nlohmann/json.hpp>

#include <string>

namespace compasscal::io {

/// The deepest nesting a compasscal JSON file may have (its own files nest at most 5 deep): anything deeper
/// is refused while parsing, before a value is built.
inline constexpr int kMaxJsonDepth = 32;

/// Parses `text`; throws InputError ("SOURCE: not valid JSON: ...", "SOURCE: PATH: nested deeper than 32
/// levels", "SOURCE: PATH: key 'k' appears twice").
nlohmann::json parse_json_input(const std::string& text, const std::string& source);

/// A JSON value as a message names it: a scalar as written (cut after 64 bytes), an array or object by its
/// kind and size, never the whole value.
std::string describe_json(const nlohmann::json& v);

/// `doc` as text for a file: strings that are not UTF-8 (a file name, say) get U+FFFD in place of the bad
/// bytes instead of failing the whole write after the computation.
std::string dump_json(const nlohmann::json& doc, int indent);

}  // namespace compasscal::io
