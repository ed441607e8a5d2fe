#pragma once
// JSON of kinojgm's model files on nlohmann-json (Debian's nlohmann-json3-dev):
// a bounded parse that reports failures as a Status (never an exception), the
// shortest round-trip number format of the writer, and typed member access whose
// messages name the member ("kernel.sigma_f: ..."). Private to the library: nothing
// here is installed, and no nlohmann type appears in an installed header.

#include <Eigen/Core>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "kinojgm/core/result.hpp"

namespace kinojgm {
namespace detail {

using Json = nlohmann::json;

/// Resource limit of parseJson(): the most values (numbers, strings, literals,
/// arrays and objects) a document may hold. The largest model kinojgm writes (a
/// residual model of three 1024-point sparse GPs) holds about 3.2 million.
inline constexpr std::size_t kMaxJsonValues = std::size_t{1} << 22;
/// Resource limit of parseJson(): the deepest nesting of arrays and objects.
inline constexpr int kMaxJsonDepth = 64;

/// Parses a complete JSON document (one value, surrounded only by whitespace).
/// kParseError with "line L, column C: ..." for malformed or truncated text,
/// "number out of range" for numbers above the double range, "nesting deeper than
/// 64", or "more than 4194304 values (the model-file limit)"; the last is checked
/// by counting commas before anything is parsed or allocated. Numbers below the
/// smallest subnormal read as 0 (or the nearest subnormal), as strtod rounds them.
/// Never throws.
Result<Json> parseJson(std::string_view text);

/// Member `key` of an object, or null when absent or `obj` is not an object.
const Json* findMember(const Json& obj, std::string_view key);

/// Appends the shortest decimal that reads back as exactly x (std::to_chars).
/// Precondition: x is finite.
void appendNumber(std::string* out, double x);
/// Appends a quoted, escaped JSON string; bytes that are not UTF-8 become U+FFFD
/// (a JSON document is UTF-8, so the file stays readable).
void appendString(std::string* out, std::string_view s);
/// Appends [a, b, ...].
void appendArray(std::string* out, const Eigen::Ref<const Eigen::VectorXd>& v);
/// Appends [[row 0], [row 1], ...], one row per line at `indent` spaces.
void appendMatrix(std::string* out, const Eigen::Ref<const Eigen::MatrixXd>& m, int indent);

// Typed access with messages that name the field ("kernel.sigma_f: ...").
Result<double> getNumber(const Json& obj, std::string_view key, std::string_view path);
Result<std::string> getString(const Json& obj, std::string_view key, std::string_view path);
/// A numeric array; `size` >= 0 requires that length (checked before allocating).
Result<Eigen::VectorXd> getVector(const Json& obj, std::string_view key, std::string_view path,
                                  Eigen::Index size = -1);
/// An array of equally long numeric arrays; rows/cols >= 0 require those sizes.
Result<Eigen::MatrixXd> getMatrix(const Json& obj, std::string_view key, std::string_view path,
                                  Eigen::Index rows = -1, Eigen::Index cols = -1);

}  // namespace detail
}  // namespace kinojgm
