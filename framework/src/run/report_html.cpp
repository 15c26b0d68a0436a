#include "report_html.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <regex>
#include <utility>

namespace issmpc::internal {
namespace {

std::string Format(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, v);
  return buf;
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t pos = text.find(from); pos != std::string::npos; pos = text.find(from, pos + to.size()))
    text.replace(pos, from.size(), to);
  return text;
}

/// The page's style: readable tables, figures that fit the width.
const char* const kStyle = R"(
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; } h3 { font-size: 1.05em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f3f3f3; } table.sortable th { cursor: pointer; } table.sortable th:hover { background: #e4e4e4; }
th.sorted-asc::after { content: " \25B2"; } th.sorted-desc::after { content: " \25BC"; }
figure { margin: 1em 0 2em; } figcaption { font-weight: bold; margin-bottom: 0.3em; }
svg.figure { max-width: 100%; height: auto; border: 1px solid #eee; }
pre { background: #f7f7f7; padding: 1em; overflow-x: auto; font-size: 0.85em; }
nav a { margin-right: 1em; } div.wide { overflow-x: auto; } summary { cursor: pointer; margin: 0.5em 0; }
)";

/// Sorting: a click on a header of a sortable table orders its rows by that column (numbers by their
/// data-value, text alphabetically), a second click reverses.
const char* const kScript = R"(
document.querySelectorAll("table.sortable").forEach(function (table) {
  table.querySelectorAll("th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      var asc = !th.classList.contains("sorted-asc");
      table.querySelectorAll("th").forEach(function (h) { h.classList.remove("sorted-asc", "sorted-desc"); });
      th.classList.add(asc ? "sorted-asc" : "sorted-desc");
      function key(row) {
        var cell = row.cells[col];
        if (!cell) return "";
        var v = cell.getAttribute("data-value");
        return v === null ? cell.textContent : parseFloat(v);
      }
      rows.sort(function (a, b) {
        var x = key(a), y = key(b);
        var r = (typeof x === "number" && typeof y === "number") ? x - y : String(x).localeCompare(String(y));
        return asc ? r : -r;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
)";

}  // namespace

std::string Escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

Cell Cell::Text(std::string t) {
  Cell c;
  c.text = std::move(t);
  return c;
}

Cell Cell::Number(double v) {
  Cell c;
  c.is_number = true;
  c.value = v;
  c.text = std::isfinite(v) ? Format("%.6g", v) : (std::isnan(v) ? "NaN" : (v > 0 ? "+Inf" : "-Inf"));
  return c;
}

Cell Cell::Link(std::string t, std::string target) {
  Cell c;
  c.text = std::move(t);
  c.href = std::move(target);
  return c;
}

std::string HtmlTable::Html(const std::string& id) const {
  std::string html = "<table id=\"table-" + Escape(id) + "\"" + (sortable ? " class=\"sortable\"" : "") + ">";
  const bool has_header = std::any_of(header.begin(), header.end(), [](const std::string& h) { return !h.empty(); });
  if (has_header) {
    html += "<thead><tr>";
    for (const std::string& h : header) html += "<th>" + Escape(h) + "</th>";
    html += "</tr></thead>";
  }
  html += "<tbody>";
  for (const auto& row : rows) {
    html += "<tr>";
    for (const Cell& c : row) {
      if (c.is_number) {
        html += R"(<td class="num" data-value=")" + (std::isfinite(c.value) ? Format("%.17g", c.value) : c.text) +
                "\">" + Escape(c.text) + "</td>";
      } else if (!c.href.empty()) {
        html += "<td><a href=\"" + Escape(c.href) + "\">" + Escape(c.text) + "</a></td>";
      } else {
        html += "<td>" + Escape(c.text) + "</td>";
      }
    }
    html += "</tr>";
  }
  return html + "</tbody></table>";
}

std::string FigureHtml(const std::string& name, const std::string& svg, int index) {
  const std::size_t start = svg.find("<svg");
  if (start == std::string::npos)
    return "<figure><figcaption>" + Escape(name) + "</figcaption><p>(not an SVG file)</p></figure>";
  std::string s = svg.substr(start);
  const std::string p = "f" + std::to_string(index) + "-";
  for (const char* q : {"'", "\""}) {
    s = Replace(s, std::string("id=") + q, std::string("id=") + q + p);
    s = Replace(s, std::string("href=") + q + "#", std::string("href=") + q + "#" + p);
  }
  s = Replace(s, "url(#", "url(#" + p);
  s.replace(0, 4, R"(<svg class="figure" data-figure=")" + Escape(name) + "\"");
  return "<figure id=\"figure-" + Escape(name) + "\"><figcaption>" + Escape(name) + "</figcaption>" + s + "</figure>";
}

std::string PageHtml(const std::string& title, const std::string& body) {
  std::string nav;
  static const std::regex kSection(R"re(<section id="([^"]+)"><h2>(.*?)</h2>)re");
  for (std::sregex_iterator it(body.begin(), body.end(), kSection), end; it != end; ++it)
    nav += "<a href=\"#" + (*it)[1].str() + "\">" + (*it)[2].str() + "</a>";
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + Escape(title) +
         "</title><style>" + kStyle + "</style></head><body><h1>" + Escape(title) + "</h1><nav>" + nav + "</nav>" +
         body + "<script>" + kScript + "</script></body></html>\n";
}

}  // namespace issmpc::internal
