#pragma once
// Text helpers shared by the framework and the plugins: numbers in messages and files, lists, case.
// One home for each, so a message's spelling of a number is decided in one place (docs/errors.md
// quotes them; summary and CSV files are compared byte for byte by the determinism test).
#include <string>
#include <vector>

namespace issmpc {

/// `v` as printf's "%.*g" with `significant` digits, in the C locale ("10", "0.0525", "96.52"):
/// messages pick the precision that reads well for them (6 unless a caller needs another).
std::string Num(double v, int significant = 6);

/// The shortest decimal text that reads back to exactly `v` (std::to_chars: round trip, independent
/// of the C locale), for numbers written to data files.
std::string FormatDouble(double v);

/// The items with `separator` between them ("a, b, c").
std::string Join(const std::vector<std::string>& items, const std::string& separator = ", ");

/// `s` in lower case (ASCII letters only; other bytes unchanged).
std::string Lower(std::string s);

}  // namespace issmpc
