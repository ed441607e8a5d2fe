// libFuzzer target: the CSV reader on arbitrary bytes. A parse must end in a Status
// or in a table that toCsv() writes back and parseCsv() reads to the same names and
// bit-identical values; anything else traps (scripts/fuzz).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "kinojgm/gp/csv_table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace kinojgm;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const Result<CsvTable> t = parseCsv(text);
  if (!t) return 0;
  if (t->values.cols() != static_cast<Eigen::Index>(t->columns.size()) || t->values.rows() < 1) __builtin_trap();
  if (!t->values.allFinite()) __builtin_trap();
  const Result<std::string> out = toCsv(t->columns, t->values);
  if (!out) __builtin_trap();
  const Result<CsvTable> back = parseCsv(*out);
  if (!back || back->columns != t->columns || back->values.rows() != t->values.rows() ||
      back->values.cols() != t->values.cols() || !(back->values.array() == t->values.array()).all())
    __builtin_trap();
  return 0;
}
