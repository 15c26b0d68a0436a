// The scenario layer's YAML text helpers: where a node is written ("file:line:column") and a parse
// that names the place of a syntax error (and a tab in the indentation, which yaml-cpp misreports).
#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

namespace issmpc {

/// "file:line:column" of a mark (1-based), or the file alone when the mark has no place.
std::string MarkText(const std::string& file, const YAML::Mark& m);

/// YAML::Load of `text`; a malformed text throws InputError located in `what`.
YAML::Node ParseYaml(const std::string& text, const std::string& what);

/// YAML flow text of a node, usable as the value of a `--set key=value` override.
std::string FlowText(const YAML::Node& node);

/// The text of one item of a list key at `path`: a plain value as written, or a mapping of plain
/// names and values (e.g. `{parameter: q2_mL_s, value: 0.4, at_s: 1000}`) as the one-line text
/// "{parameter: q2_mL_s, value: 0.4, at_s: 1000}", in the order written, for the stage that reads
/// the key. InputError at `where` for a nested list or mapping, or a name or value that holds one
/// of `{}[],:` (it could not be read back from that text).
std::string ListItemText(const YAML::Node& item, const std::string& path, const std::string& where);

}  // namespace issmpc
