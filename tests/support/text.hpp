#pragma once
// Small text helpers shared by the tests: substring search, lines, and a well-formedness check for the SVG
// and HTML the report writes.

#include <regex>
#include <set>
#include <string>
#include <vector>

namespace compasscal::test {

inline bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

/// The lines of `text`, without their '\n'; no empty last line for a final '\n'.
inline std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = text.find('\n', pos);
    out.push_back(text.substr(pos, end == std::string::npos ? std::string::npos : end - pos));
    if (end == std::string::npos) break;
    pos = end + 1;
  }
  return out;
}

enum class Markup { kXml, kHtml };

/// Empty when `text` is well formed: every tag closed in order, attribute values quoted, '&' only in
/// entities, no raw '<' inside a tag. As XML, a bare '>' in text is an error too; as HTML, the void elements
/// need no closing tag and <style> holds CSS, not markup. Otherwise says what is wrong and where.
inline std::string markup_problem(const std::string& text, Markup kind) {
  static const std::set<std::string> kVoid = {"meta", "br", "hr", "img", "link", "input", "wbr"};
  static const std::regex entity("^&(amp|lt|gt|quot|#39|#[0-9]+);");
  const bool html = kind == Markup::kHtml;
  std::vector<std::string> stack;
  std::size_t i = 0;
  while (i < text.size()) {
    if (html && !stack.empty() && stack.back() == "style") {
      const std::size_t end = text.find("</style>", i);
      if (end == std::string::npos) return "unterminated <style>";
      i = end;
    }
    if (text[i] == '&') {
      if (!std::regex_search(text.substr(i, 8), entity)) return "bare & near " + text.substr(i, 30);
      ++i;
      continue;
    }
    if (!html && text[i] == '>') return "bare > at " + std::to_string(i);
    if (text[i] != '<') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    char quote = 0;
    for (; j < text.size(); ++j) {
      if (quote) {
        if (text[j] == quote)
          quote = 0;
        else if (text[j] == '<')
          return "< inside an attribute at " + std::to_string(j);
      } else if (text[j] == '"' || text[j] == '\'') {
        quote = text[j];
      } else if (text[j] == '>') {
        break;
      } else if (text[j] == '<') {
        return "< inside a tag near " + text.substr(i, 40);
      }
    }
    if (j >= text.size()) return "unterminated tag at " + std::to_string(i);
    const std::string tag = text.substr(i + 1, j - i - 1);
    i = j + 1;
    if (tag.empty()) return "empty tag";
    if (tag[0] == '!' || tag[0] == '?') continue;
    const bool closing = tag[0] == '/';
    const std::string body = closing ? tag.substr(1) : tag;
    const std::string name = body.substr(0, body.find_first_of(" \t\n/"));
    if (closing) {
      if (stack.empty() || stack.back() != name)
        return "</" + name + "> closes " +
               (stack.empty() ? std::string("nothing") : "<" + stack.back() + ">");
      stack.pop_back();
    } else if (tag.back() != '/' && !(html && kVoid.count(name))) {
      stack.push_back(name);
    }
  }
  if (!stack.empty()) return "<" + stack.back() + "> never closed";
  return "";
}

}  // namespace compasscal::test
