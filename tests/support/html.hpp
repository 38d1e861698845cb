#pragma once
// A small HTML reader for the report's tests: the page as a tree of elements (tag, attributes, children,
// text with the entities decoded), so that a test finds a section by its id, a table by its caption, a cell
// by its row and column headers, and parses the numbers in it, instead of matching the markup as text. For
// the markup the report writes (text/support.hpp's markup_problem checks that it is well formed), not for
// arbitrary HTML: void elements need no closing tag, <style> holds text, comments and declarations are
// skipped.

#include <cctype>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace compasscal::test::html {

struct Element {
  std::string tag;  ///< lower case; empty for a text node
  std::map<std::string, std::string> attributes;
  std::string text;  ///< a text node's text, entities decoded
  std::vector<std::unique_ptr<Element>> children;

  /// The attribute's value, or "" when it has none.
  std::string attribute(const std::string& name) const {
    const auto it = attributes.find(name);
    return it == attributes.end() ? std::string() : it->second;
  }
  /// Whether the class attribute names `cls`.
  bool has_class(const std::string& cls) const {
    const std::string c = " " + attribute("class") + " ";
    return c.find(" " + cls + " ") != std::string::npos;
  }
};

/// `s` with the entities the report writes decoded (&amp; &lt; &gt; &quot; &#39; &#N;).
inline std::string decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out += s[i];
      continue;
    }
    const std::size_t end = s.find(';', i);
    if (end == std::string::npos) {
      out += s[i];
      continue;
    }
    const std::string e = s.substr(i + 1, end - i - 1);
    static const std::map<std::string, std::string> named = {
        {"amp", "&"}, {"lt", "<"}, {"gt", ">"}, {"quot", "\""}, {"apos", "'"}, {"nbsp", "\u00a0"}};
    if (const auto it = named.find(e); it != named.end()) {
      out += it->second;
    } else if (e.size() > 1 && e[0] == '#') {
      unsigned long c = std::strtoul(e.c_str() + 1, nullptr, 10);
      // UTF-8 of the code point.
      if (c < 0x80) {
        out += char(c);
      } else if (c < 0x800) {
        out += char(0xC0 | (c >> 6)), out += char(0x80 | (c & 0x3F));
      } else {
        out += char(0xE0 | (c >> 12)), out += char(0x80 | ((c >> 6) & 0x3F)), out += char(0x80 | (c & 0x3F));
      }
    } else {
      out += s.substr(i, end - i + 1);
    }
    i = end;
  }
  return out;
}

/// The page as a tree under a root element of tag "#document".
inline std::unique_ptr<Element> parse(const std::string& page) {
  static const std::set<std::string> kVoid = {"meta", "br", "hr", "img", "link", "input", "wbr"};
  auto root = std::make_unique<Element>();
  root->tag = "#document";
  std::vector<Element*> open = {root.get()};
  auto add_text = [&](const std::string& raw) {
    if (raw.empty()) return;
    auto t = std::make_unique<Element>();
    t->text = decode(raw);
    open.back()->children.push_back(std::move(t));
  };
  std::size_t i = 0;
  while (i < page.size()) {
    const std::size_t lt = page.find('<', i);
    add_text(page.substr(i, lt == std::string::npos ? std::string::npos : lt - i));
    if (lt == std::string::npos) break;
    if (page.compare(lt, 4, "<!--") == 0) {
      const std::size_t end = page.find("-->", lt);
      i = end == std::string::npos ? page.size() : end + 3;
      continue;
    }
    // The end of the tag, outside quoted attribute values.
    std::size_t j = lt + 1;
    for (char quote = 0; j < page.size(); ++j) {
      if (quote) {
        if (page[j] == quote) quote = 0;
      } else if (page[j] == '"' || page[j] == '\'') {
        quote = page[j];
      } else if (page[j] == '>') {
        break;
      }
    }
    const std::string tag = page.substr(lt + 1, j - lt - 1);
    i = j + 1;
    if (tag.empty() || tag[0] == '!' || tag[0] == '?') continue;
    if (tag[0] == '/') {
      const std::string name = tag.substr(1, tag.find_first_of(" \t\n", 1) - 1);
      // Close up to the matching open element (the report's markup is well formed: it is the last one).
      for (std::size_t k = open.size(); k-- > 1;)
        if (open[k]->tag == name) {
          open.resize(k);
          break;
        }
      continue;
    }
    const std::size_t name_end = tag.find_first_of(" \t\n/");
    auto e = std::make_unique<Element>();
    e->tag = tag.substr(0, name_end);
    for (char& c : e->tag) c = char(std::tolower(static_cast<unsigned char>(c)));
    // Attributes: name, or name="value" / name='value'.
    for (std::size_t k = name_end; k != std::string::npos && k < tag.size();) {
      while (k < tag.size() && (std::isspace(static_cast<unsigned char>(tag[k])) || tag[k] == '/')) ++k;
      const std::size_t name_start = k;
      while (k < tag.size() && tag[k] != '=' && tag[k] != '/' &&
             !std::isspace(static_cast<unsigned char>(tag[k])))
        ++k;
      if (k == name_start) break;
      const std::string name = tag.substr(name_start, k - name_start);
      std::string value;
      if (k < tag.size() && tag[k] == '=') {
        ++k;
        if (k < tag.size() && (tag[k] == '"' || tag[k] == '\'')) {
          const std::size_t close = tag.find(tag[k], k + 1);
          value = tag.substr(k + 1, close == std::string::npos ? std::string::npos : close - k - 1);
          k = close == std::string::npos ? tag.size() : close + 1;
        } else {
          const std::size_t v = k;
          while (k < tag.size() && !std::isspace(static_cast<unsigned char>(tag[k]))) ++k;
          value = tag.substr(v, k - v);
        }
      }
      e->attributes[name] = decode(value);
    }
    Element* raw = e.get();
    const bool self_closing = tag.back() == '/' || kVoid.count(raw->tag);
    open.back()->children.push_back(std::move(e));
    if (self_closing) continue;
    if (raw->tag == "style" || raw->tag == "script") {  // raw text up to the closing tag
      const std::size_t end = page.find("</" + raw->tag, i);
      auto t = std::make_unique<Element>();
      t->text = page.substr(i, end == std::string::npos ? std::string::npos : end - i);
      raw->children.push_back(std::move(t));
      i = end == std::string::npos ? page.size() : page.find('>', end) + 1;
      continue;
    }
    open.push_back(raw);
  }
  return root;
}

/// Every element under `e` (depth first, `e` itself excluded) for which `pred` holds.
inline std::vector<const Element*> find_all(const Element& e,
                                            const std::function<bool(const Element&)>& pred) {
  std::vector<const Element*> out;
  std::function<void(const Element&)> walk = [&](const Element& n) {
    for (const auto& c : n.children) {
      if (!c->tag.empty() && pred(*c)) out.push_back(c.get());
      walk(*c);
    }
  };
  walk(e);
  return out;
}

inline std::vector<const Element*> by_tag(const Element& e, const std::string& tag) {
  return find_all(e, [&](const Element& n) { return n.tag == tag; });
}

/// The element with that id, or nullptr.
inline const Element* by_id(const Element& e, const std::string& id) {
  const auto all = find_all(e, [&](const Element& n) { return n.attribute("id") == id; });
  return all.empty() ? nullptr : all.front();
}

/// The text of `e` and everything under it, entities decoded, runs of white space as one space, trimmed.
inline std::string text(const Element& e) {
  std::string raw;
  std::function<void(const Element&)> walk = [&](const Element& n) {
    if (n.tag.empty()) raw += n.text;
    if (n.tag == "style" || n.tag == "script") return;
    for (const auto& c : n.children) walk(*c);
  };
  walk(e);
  std::string out;
  for (const char c : raw) {
    const bool space = c == ' ' || c == '\n' || c == '\t' || c == '\r';
    if (space) {
      if (!out.empty() && out.back() != ' ') out += ' ';
    } else {
      out += c;
    }
  }
  if (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

/// A table as text: its caption and each row's cells (th and td, in order).
struct Table {
  std::string caption;
  std::vector<std::vector<std::string>> rows;

  /// The index of the first column whose header (in any row) is `header`, or -1.
  int column(const std::string& header) const {
    for (const auto& r : rows)
      for (std::size_t k = 0; k < r.size(); ++k)
        if (r[k] == header) return int(k);
    return -1;
  }
  /// The first row whose first cell starts with `label`, or nullptr.
  const std::vector<std::string>* row(const std::string& label) const {
    for (const auto& r : rows)
      if (!r.empty() && r[0].rfind(label, 0) == 0) return &r;
    return nullptr;
  }
  /// The cell in the row labelled `label` and the column headed `header` (a column index counted over the
  /// row's cells; headers spanning columns are not expanded), or "" when there is none.
  std::string cell(const std::string& label, const std::string& header) const {
    const auto* r = row(label);
    const int k = column(header);
    if (!r || k < 0 || std::size_t(k) >= r->size()) return "";
    return (*r)[std::size_t(k)];
  }
};

inline Table table_of(const Element& t) {
  Table out;
  for (const Element* c : by_tag(t, "caption")) out.caption = text(*c);
  for (const Element* tr : by_tag(t, "tr")) {
    std::vector<std::string> cells;
    for (const auto& c : tr->children)
      if (c->tag == "td" || c->tag == "th") cells.push_back(text(*c));
    out.rows.push_back(cells);
  }
  return out;
}

/// The tables under `e`.
inline std::vector<Table> tables(const Element& e) {
  std::vector<Table> out;
  for (const Element* t : by_tag(e, "table")) out.push_back(table_of(*t));
  return out;
}

/// The first table under `e` whose caption starts with `caption`; an empty table when there is none.
inline Table table(const Element& e, const std::string& caption) {
  for (const Table& t : tables(e))
    if (t.caption.rfind(caption, 0) == 0) return t;
  return {};
}

/// The numbers in a text, in order: "3268.977 ± 0.408" gives {3268.977, 0.408}, "252 / 31" {252, 31},
/// "2.5e-07" {2.5e-07}; a minus sign written as U+2212 counts as '-'.
inline std::vector<double> numbers(const std::string& text) {
  static const std::string kMinus = "\u2212";
  std::string s;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text.compare(i, kMinus.size(), kMinus) == 0) {
      s += '-';
      i += kMinus.size() - 1;
    } else {
      s += text[i];
    }
  }
  static const std::regex number(R"re([-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)re");
  std::vector<double> out;
  for (auto it = std::sregex_iterator(s.begin(), s.end(), number); it != std::sregex_iterator(); ++it)
    out.push_back(std::strtod(it->str().c_str(), nullptr));
  return out;
}

/// Half a unit in the last of `decimals` printed decimals: the most a correctly rounded figure differs from
/// the value it prints.
inline double half_unit(int decimals) {
  double u = 0.5;
  for (int k = 0; k < decimals; ++k) u /= 10.0;
  return u * (1.0 + 1e-9);
}

}  // namespace compasscal::test::html
