#include "json_input.hpp"

#include "compasscal/io/errors.hpp"

#include <fmt/format.h>

#include <set>
#include <vector>

namespace compasscal::io {

using nlohmann::json;

nlohmann::json parse_json_input(const std::string& text, const std::string& source) {
  // One frame per open object or array: the keys seen so far (objects) and the name it has in its parent,
  // so that a problem is named by its path.
  struct Frame {
    bool object = false;
    std::set<std::string> keys;
    std::string path;
    std::string last_key;
    std::size_t index = 0;
  };
  std::vector<Frame> frames;
  const auto child_path = [&]() -> std::string {
    if (frames.empty()) return "$";
    const Frame& f = frames.back();
    const std::string name = f.object ? (f.path == "$" ? "" : f.path + ".") + printable(f.last_key)
                                      : fmt::format("{}[{}]", f.path, f.index);
    return name;
  };
  const auto value_done = [&] {
    if (!frames.empty() && !frames.back().object) ++frames.back().index;
  };
  const json::parser_callback_t cb = [&](int depth, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start: {
        if (depth >= kMaxJsonDepth)
          throw InputError::at_path(source, child_path(),
                                    fmt::format("nested deeper than {} levels", kMaxJsonDepth));
        Frame f;
        f.object = event == json::parse_event_t::object_start;
        f.path = child_path();
        frames.push_back(std::move(f));
        break;
      }
      case json::parse_event_t::key: {
        Frame& f = frames.back();
        f.last_key = parsed.get<std::string>();
        if (!f.keys.insert(f.last_key).second)
          throw InputError::at_path(source, f.path, fmt::format("key {} appears twice", excerpt(f.last_key)));
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        frames.pop_back();
        value_done();
        break;
      case json::parse_event_t::value:
        value_done();
        break;
    }
    return true;
  };
  try {
    return json::parse(text, cb);
  } catch (const json::exception& e) {
    // parse_error for malformed text, out_of_range (406) for a number that overflows a double, e.g. 1e999.
    // The parser's message quotes the bytes it read last: escaped, as every message quotes input.
    throw InputError(fmt::format("{}: not valid JSON: {}", source, escaped(e.what())));
  }
}

std::string describe_json(const nlohmann::json& v) {
  if (v.is_array()) return fmt::format("an array of {} elements", v.size());
  if (v.is_object()) return fmt::format("an object of {} keys", v.size());
  std::string text = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > kMaxQuoted)
    text = text.substr(0, kMaxQuoted) + fmt::format("... ({} bytes)", text.size());
  return text;
}

std::string dump_json(const nlohmann::json& doc, int indent) {
  return doc.dump(indent, ' ', false, json::error_handler_t::replace);
}

}  // namespace compasscal::io
