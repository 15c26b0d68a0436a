#include "yaml_text.h"

#include "issmpc/error.h"

namespace issmpc {
namespace {

/// yaml-cpp reports a tab in the indentation as some other error ("illegal map value"); the first line up
/// to the error that is indented with a tab is named (YAML allows only spaces there).
std::string TabHint(const std::string& text, int error_line) {
  std::size_t start = 0;
  for (int line = 0; start <= text.size() && line <= error_line; ++line) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::size_t first = text.find_first_not_of(' ', start);
    if (first < end && text[first] == '\t') {
      return " (line " + std::to_string(line + 1) + " is indented with a tab: YAML indentation must use spaces)";
    }
    start = end + 1;
  }
  return {};
}

}  // namespace

std::string MarkText(const std::string& file, const YAML::Mark& m) {
  if (m.line < 0) return file;
  return file + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1);
}

YAML::Node ParseYaml(const std::string& text, const std::string& what) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(MarkText(what, e.mark) + ": malformed YAML: " + e.msg + TabHint(text, e.mark.line));
  }
}

std::string FlowText(const YAML::Node& node) {
  YAML::Emitter e;
  e << YAML::Flow << node;
  return e.c_str();
}

std::string ListItemText(const YAML::Node& item, const std::string& path, const std::string& where) {
  if (item.IsScalar()) return item.Scalar();
  const std::string allowed = "' items must be plain values or mappings of plain names and values";
  if (!item.IsMap()) throw InputError(where + ": '" + path + allowed + ", not lists");
  auto plain = [&](const YAML::Node& n, const char* what) {
    if (!n.IsScalar()) throw InputError(where + ": '" + path + allowed + " (a " + what + " is not plain)");
    const std::string& text = n.Scalar();
    if (text.find_first_of("{}[],:") != std::string::npos) {
      throw InputError(where + ": '" + path + "' item: the " + what + " '" + text +
                       "' holds one of {}[],: (a name or a number is expected)");
    }
    return text;
  };
  std::string text = "{";
  for (auto it = item.begin(); it != item.end(); ++it) {
    const YAML::Node k = it->first;  // copies: the iterator yields a temporary pair
    const YAML::Node v = it->second;
    text += (text.size() > 1 ? ", " : "") + plain(k, "name") + ": " + plain(v, "value");
  }
  return text + "}";
}

}  // namespace issmpc
