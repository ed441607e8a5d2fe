#pragma once
// A small, strict JSON reader and writer for kinojgm's model files (RFC 8259:
// objects, arrays, strings with escapes, numbers, true/false/null). Private to the
// library: nothing here is installed.

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "kinojgm/core/result.hpp"

namespace kinojgm {
namespace detail {

/// A parsed JSON value.
struct JsonValue {
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };
  Type type{Type::kNull};
  bool boolean{false};
  double number{0.0};
  std::string string;
  std::vector<JsonValue> array;
  std::vector<std::pair<std::string, JsonValue>> object;  // In file order.

  /// The member `key` of an object, or null when absent (or not an object).
  const JsonValue* find(std::string_view key) const;
};

/// Resource limit of parseJson(): the most values (numbers, strings, literals,
/// arrays and objects) a document may hold. A parsed value takes about 125 bytes,
/// so the limit bounds the parse at about 520 MB; the largest model kinojgm writes
/// (a residual model of three 1024-point sparse GPs) holds about 3.2 million.
inline constexpr std::size_t kMaxJsonValues = std::size_t{1} << 22;

/// Parses a complete JSON document (one value, surrounded only by whitespace).
/// kParseError with "line L, column C: ..." for malformed or truncated text, nesting
/// deeper than 64, more than kMaxJsonValues values, numbers above the double range,
/// or invalid escapes. Numbers below the smallest subnormal read as 0 (or the
/// nearest subnormal), as strtod rounds them.
Result<JsonValue> parseJson(std::string_view text);

/// Outcome of parseDecimal().
enum class DecimalParse { kOk, kInvalid, kOverflow, kNotFinite };
/// Parses all of [first, last) as a decimal floating-point number with
/// std::from_chars (no leading '+', no whitespace). A magnitude below the double
/// range rounds to the nearest representable value (0 or a subnormal); one above it
/// is kOverflow; "nan" or "inf" is kNotFinite; anything else that is not exactly
/// one number is kInvalid.
DecimalParse parseDecimal(const char* first, const char* last, double* out);

/// Appends the shortest decimal that reads back as exactly x (std::to_chars).
/// Precondition: x is finite.
void appendNumber(std::string* out, double x);
/// Appends a quoted, escaped JSON string.
void appendString(std::string* out, std::string_view s);
/// Appends [a, b, ...].
void appendArray(std::string* out, const Eigen::Ref<const Eigen::VectorXd>& v);
/// Appends [[row 0], [row 1], ...], one row per line at `indent` spaces.
void appendMatrix(std::string* out, const Eigen::Ref<const Eigen::MatrixXd>& m, int indent);

// Typed access with messages that name the field ("kernel.sigma_f: ...").
Result<double> getNumber(const JsonValue& obj, std::string_view key, std::string_view path);
Result<std::string> getString(const JsonValue& obj, std::string_view key, std::string_view path);
/// A numeric array; `size` >= 0 requires that length.
Result<Eigen::VectorXd> getVector(const JsonValue& obj, std::string_view key, std::string_view path,
                                  Eigen::Index size = -1);
/// An array of equally long numeric arrays; rows/cols >= 0 require those sizes.
Result<Eigen::MatrixXd> getMatrix(const JsonValue& obj, std::string_view key, std::string_view path,
                                  Eigen::Index rows = -1, Eigen::Index cols = -1);

}  // namespace detail
}  // namespace kinojgm
