#include "kinojgm/gp/csv_table.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <set>
#include <string>
#include <system_error>

#include "json.hpp"
#include "kinojgm/gp/model_file.hpp"

namespace kinojgm {

int CsvTable::columnIndex(std::string_view name) const {
  for (std::size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == name) return static_cast<int>(i);
  return -1;
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Outcome of parseDecimal().
enum class DecimalParse { kOk, kInvalid, kOverflow, kNotFinite };

// Parses all of [first, last) as a decimal floating-point number with
// std::from_chars (no leading '+', no whitespace). A magnitude below the double
// range rounds to the nearest representable value (0 or a subnormal); one above it
// is kOverflow; "nan" or "inf" is kNotFinite; anything else that is not exactly
// one number is kInvalid.
DecimalParse parseDecimal(const char* first, const char* last, double* out) {
  if (first == last) return DecimalParse::kInvalid;
  double v = 0.0;
  const std::from_chars_result r = std::from_chars(first, last, v);
  if (r.ptr != last) return DecimalParse::kInvalid;
  if (r.ec == std::errc::result_out_of_range) {
    // from_chars reports underflow and overflow alike and leaves v unset; strtod
    // rounds an underflow to 0 or a subnormal and an overflow to +-HUGE_VAL.
    const std::string copy(first, last);
    v = std::strtod(copy.c_str(), nullptr);
    if (!std::isfinite(v)) return DecimalParse::kOverflow;
  } else if (r.ec != std::errc()) {
    return DecimalParse::kInvalid;
  } else if (!std::isfinite(v)) {
    return DecimalParse::kNotFinite;
  }
  *out = v;
  return DecimalParse::kOk;
}

Error lineError(std::size_t line, const std::string& what) {
  return Error(Status::kParseError, "CSV line " + std::to_string(line) + ": " + what);
}

// Splits a header line into names, honouring double quotes.
Result<std::vector<std::string>> splitHeader(std::string_view line, std::size_t lineno) {
  std::vector<std::string> out;
  std::size_t i = 0;
  for (;;) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::string name;
    if (i < line.size() && line[i] == '"') {
      ++i;
      for (;;) {
        if (i >= line.size()) return lineError(lineno, "unterminated quoted column name");
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            name.push_back('"');
            i += 2;
            continue;
          }
          ++i;
          break;
        }
        name.push_back(line[i++]);
      }
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      if (i < line.size() && line[i] != ',') return lineError(lineno, "text after a quoted column name");
    } else {
      const std::size_t comma = line.find(',', i);
      name = std::string(trim(line.substr(i, comma == std::string_view::npos ? std::string_view::npos : comma - i)));
      i = comma == std::string_view::npos ? line.size() : comma;
    }
    if (name.empty()) return lineError(lineno, "empty column name in the header (column " + std::to_string(out.size() + 1) + ")");
    out.push_back(std::move(name));
    if (i >= line.size()) break;
    ++i;  // ','
  }
  return out;
}

}  // namespace

Result<CsvTable> parseCsv(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  CsvTable table;
  std::vector<double> values;
  std::size_t lineno = 0, pos = 0;
  bool have_header = false;
  std::size_t rows = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (trim(line).empty()) continue;
    if (!have_header) {
      Result<std::vector<std::string>> names = splitHeader(line, lineno);
      if (!names) return Error(names.status(), names.message());
      std::set<std::string> seen;
      for (const std::string& n : *names)
        if (!seen.insert(n).second) return lineError(lineno, "duplicate column name '" + n + "'");
      table.columns = std::move(*names);
      have_header = true;
      continue;
    }
    std::size_t field = 0, i = 0;
    for (;;) {
      const std::size_t comma = line.find(',', i);
      const std::string_view raw = line.substr(i, comma == std::string_view::npos ? std::string_view::npos : comma - i);
      const std::string_view f = trim(raw);
      if (field >= table.columns.size())
        return lineError(lineno, "more than the " + std::to_string(table.columns.size()) + " fields of the header");
      const std::string& col = table.columns[field];
      if (f.empty()) return lineError(lineno, "column '" + col + "' is empty");
      double v = 0.0;
      const char* first = f.data();
      const char* last = f.data() + f.size();
      // One optional sign: a '+' is skipped unless another sign follows ("+-1").
      if (*first == '+' && first + 1 != last && first[1] != '-' && first[1] != '+') ++first;
      const DecimalParse r = parseDecimal(first, last, &v);
      if (r == DecimalParse::kOverflow)
        return lineError(lineno, "column '" + col + "': " + std::string(f) + " is beyond the range of a double");
      if (r == DecimalParse::kNotFinite)
        return lineError(lineno, "column '" + col + "': " + std::string(f) + " is not finite");
      if (r != DecimalParse::kOk)
        return lineError(lineno, "column '" + col + "': '" + std::string(f) + "' is not a number");
      values.push_back(v);
      ++field;
      if (comma == std::string_view::npos) break;
      i = comma + 1;
    }
    if (field != table.columns.size())
      return lineError(lineno, std::to_string(field) + " fields, expected " + std::to_string(table.columns.size()) +
                                   " (missing columns)");
    ++rows;
  }
  if (!have_header) return Error(Status::kParseError, "CSV: empty file (no header row)");
  if (rows == 0) return Error(Status::kParseError, "CSV: no data rows after the header");
  const Eigen::Index cols = static_cast<Eigen::Index>(table.columns.size());
  table.values = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      values.data(), static_cast<Eigen::Index>(rows), cols);
  return table;
}

Result<CsvTable> readCsv(const std::string& path) {
  Result<std::string> text = detail::readTextFile(path);
  if (!text) return Error(text.status(), text.message());
  Result<CsvTable> t = parseCsv(*text);
  if (!t) return Error(t.status(), path + ": " + t.message());
  return t;
}

Result<std::string> toCsv(const std::vector<std::string>& columns, const Eigen::Ref<const Eigen::MatrixXd>& values) {
  if (columns.empty() || static_cast<Eigen::Index>(columns.size()) != values.cols())
    return Error(Status::kInvalidArgument, "toCsv: " + std::to_string(columns.size()) + " names for " +
                                               std::to_string(values.cols()) + " columns");
  std::string out;
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (c) out.push_back(',');
    // Quoted when the name would not read back unquoted: a comma, a quote or a
    // carriage return (stripped at a line end), spaces or tabs at either end
    // (trimmed), or a leading byte-order mark (stripped).
    const std::string& name = columns[c];
    const bool quote = name.find_first_of(",\"\r") != std::string::npos ||
                       (!name.empty() && (name.front() == ' ' || name.front() == '\t' || name.back() == ' ' ||
                                          name.back() == '\t')) ||
                       name.compare(0, 3, "\xEF\xBB\xBF") == 0;
    if (quote) out.push_back('"');
    for (char ch : columns[c]) {
      if (ch == '"') out.push_back('"');
      out.push_back(ch);
    }
    if (quote) out.push_back('"');
  }
  out.push_back('\n');
  for (Eigen::Index r = 0; r < values.rows(); ++r) {
    for (Eigen::Index c = 0; c < values.cols(); ++c) {
      if (c) out.push_back(',');
      if (std::isfinite(values(r, c))) {
        detail::appendNumber(&out, values(r, c));
      } else {
        out += "nan";
      }
    }
    out.push_back('\n');
  }
  return out;
}

Check writeCsv(const std::string& path, const std::vector<std::string>& columns,
               const Eigen::Ref<const Eigen::MatrixXd>& values) {
  Result<std::string> text = toCsv(columns, values);
  if (!text) return Error(text.status(), text.message());
  return detail::writeTextFile(path, *text);
}

}  // namespace kinojgm
