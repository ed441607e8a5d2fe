#pragma once
/// @file
/// Numeric CSV tables with a header row: the data files of the kinojgm-gp tool.

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "kinojgm/core/result.hpp"

namespace kinojgm {

/// A numeric table: named columns and one row per sample.
struct CsvTable {
  std::vector<std::string> columns;  ///< Header names, in file order.
  Eigen::MatrixXd values;            ///< rows x columns.size().

  /// Index of the column called `name`, or -1.
  int columnIndex(std::string_view name) const;
};

/// Parses comma-separated text: a header row of names (optionally in double
/// quotes, "" escaping a quote), then rows of finite decimal numbers. Accepts LF or
/// CRLF line ends, a UTF-8 byte-order mark, spaces around fields, and blank lines.
/// kParseError, naming the line and column, for an empty text, a missing header or
/// no data rows, an empty or duplicate column name, a row with the wrong number of
/// fields, a field that is not a number (one optional sign: "+-1" is not), a NaN or
/// infinite value, or a magnitude above the double range. A magnitude below it
/// ("1e-400") rounds to 0 or the nearest subnormal, as strtod does. Texts above
/// 256 MiB are refused by readCsv() (kIoError).
Result<CsvTable> parseCsv(std::string_view text);

/// parseCsv() of a file; kIoError when it cannot be read.
Result<CsvTable> readCsv(const std::string& path);

/// The table as CSV text: the header (a name is quoted when it holds a comma, a
/// quote or a carriage return, starts or ends with a space or tab, or starts with a byte-order mark, so
/// that parseCsv() reads it back unchanged), then every value as the shortest
/// decimal that reads back exactly. kInvalidArgument when the sizes disagree.
Result<std::string> toCsv(const std::vector<std::string>& columns, const Eigen::Ref<const Eigen::MatrixXd>& values);

/// Writes toCsv() to `path`; kIoError when it cannot be written.
Check writeCsv(const std::string& path, const std::vector<std::string>& columns,
               const Eigen::Ref<const Eigen::MatrixXd>& values);

}  // namespace kinojgm
