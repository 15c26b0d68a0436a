#pragma once
// Internal to the run layer: the HTML pieces of report.html (report.cpp) — escaped text, tables
// whose numeric cells carry their full value, inline SVG figures and the page with its style and
// its sorting script. Nothing here reads a file.
#include <string>
#include <vector>

namespace issmpc::internal {

/// `text` with &, <, >, " and ' escaped for HTML text and attribute values.
std::string Escape(const std::string& text);

/// One table cell: text, a number (shown with 6 significant digits, its full value in data-value) or
/// a link.
struct Cell {
  std::string text, href;
  bool is_number = false;
  double value = 0;
  static Cell Text(std::string t);
  static Cell Number(double v);
  static Cell Link(std::string t, std::string target);
};

struct HtmlTable {
  HtmlTable() = default;
  explicit HtmlTable(std::vector<std::string> columns) : header(std::move(columns)) {}
  std::vector<std::string> header;
  std::vector<std::vector<Cell>> rows;
  bool sortable = false;  ///< a click on a column header sorts by it (numbers by value)
  /// The table, with id="table-<id>".
  std::string Html(const std::string& id) const;
};

/// A figure's SVG text (as gnuplot writes it) inline, in a <figure> captioned `name`; its ids are
/// prefixed with the figure's index so that several figures on one page do not share one.
std::string FigureHtml(const std::string& name, const std::string& svg, int index);

/// The whole page: `title`, the style, a table of contents of the body's <h2> sections, `body` and
/// the sorting script.
std::string PageHtml(const std::string& title, const std::string& body);

}  // namespace issmpc::internal
