#include "json.hpp"

#include <charconv>
#include <cmath>
#include <exception>
#include <string>

namespace kinojgm {
namespace detail {

namespace {

Error fieldError(std::string_view path, std::string_view key, const std::string& what) {
  std::string p(path);
  if (!p.empty()) p += '.';
  p += key;
  return Error(Status::kParseError, p + ": " + what);
}

// nlohmann's messages start with "[json.exception.<kind>.<id>] "; what follows
// names the line and column ("parse error at line 3, column 7: ...").
std::string withoutExceptionId(const char* what) {
  std::string m(what);
  if (!m.empty() && m.front() == '[') {
    const std::size_t close = m.find("] ");
    if (close != std::string::npos) m.erase(0, close + 2);
  }
  constexpr std::string_view kPrefix = "parse error at ";
  if (m.compare(0, kPrefix.size(), kPrefix) == 0) m.erase(0, kPrefix.size());
  return m;
}

}  // namespace

Result<Json> parseJson(std::string_view text) {
  // Every comma outside a string separates two values, so more than
  // kMaxJsonValues - 1 of them prove the limit is exceeded: refuse before parsing
  // (and allocating) anything. The count during the parse is the exact check.
  std::size_t commas = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == ',') {
      ++commas;
    }
  }
  const std::string too_many = "more than " + std::to_string(kMaxJsonValues) + " values (the model-file limit)";
  if (commas >= kMaxJsonValues) return Error(Status::kParseError, too_many);

  // The callback sees every value before it is stored; once a limit is exceeded it
  // discards everything (nothing more is kept) and the parse fails below.
  std::size_t values = 0;
  bool too_deep = false, too_big = false;
  auto bound = [&](int depth, Json::parse_event_t event, Json&) {
    if (too_deep || too_big) return false;
    if (event == Json::parse_event_t::value || event == Json::parse_event_t::object_start ||
        event == Json::parse_event_t::array_start) {
      if (depth > kMaxJsonDepth) too_deep = true;
      if (++values > kMaxJsonValues) too_big = true;
    }
    return !(too_deep || too_big);
  };
  try {
    Json doc = Json::parse(text.begin(), text.end(), bound, /*allow_exceptions=*/true, /*ignore_comments=*/false);
    if (too_deep) return Error(Status::kParseError, "nesting deeper than " + std::to_string(kMaxJsonDepth));
    if (too_big) return Error(Status::kParseError, too_many);
    return doc;
  } catch (const Json::out_of_range& e) {  // 406: a number above the double range.
    return Error(Status::kParseError, "number out of range: " + withoutExceptionId(e.what()));
  } catch (const std::exception& e) {  // parse_error (with line and column) or bad_alloc.
    return Error(Status::kParseError, withoutExceptionId(e.what()));
  }
}

const Json* findMember(const Json& obj, std::string_view key) {
  if (!obj.is_object()) return nullptr;
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

void appendNumber(std::string* out, double x) {
  char buf[64];
  const std::to_chars_result r = std::to_chars(buf, buf + sizeof(buf), x);
  out->append(buf, r.ptr);
}

void appendString(std::string* out, std::string_view s) {
  *out += Json(std::string(s)).dump(-1, ' ', /*ensure_ascii=*/false, Json::error_handler_t::replace);
}

void appendArray(std::string* out, const Eigen::Ref<const Eigen::VectorXd>& v) {
  out->push_back('[');
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) *out += ", ";
    appendNumber(out, v(i));
  }
  out->push_back(']');
}

void appendMatrix(std::string* out, const Eigen::Ref<const Eigen::MatrixXd>& m, int indent) {
  out->push_back('[');
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    *out += r ? ",\n" : "\n";
    out->append(static_cast<std::size_t>(indent + 2), ' ');
    appendArray(out, m.row(r).transpose());
  }
  if (m.rows()) {
    out->push_back('\n');
    out->append(static_cast<std::size_t>(indent), ' ');
  }
  out->push_back(']');
}

Result<double> getNumber(const Json& obj, std::string_view key, std::string_view path) {
  const Json* v = findMember(obj, key);
  if (!v) return fieldError(path, key, "missing");
  if (!v->is_number()) return fieldError(path, key, "expected a number");
  return v->get<double>();
}

Result<std::string> getString(const Json& obj, std::string_view key, std::string_view path) {
  const Json* v = findMember(obj, key);
  if (!v) return fieldError(path, key, "missing");
  if (!v->is_string()) return fieldError(path, key, "expected a string");
  return v->get_ref<const std::string&>();
}

namespace {
Result<Eigen::VectorXd> toVector(const Json& v, std::string_view path, std::string_view key, Eigen::Index size) {
  if (!v.is_array()) return fieldError(path, key, "expected an array of numbers");
  if (size >= 0 && static_cast<Eigen::Index>(v.size()) != size)
    return fieldError(path, key, "expected " + std::to_string(size) + " numbers, found " + std::to_string(v.size()));
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) return fieldError(path, key, "element " + std::to_string(i) + " is not a number");
    out(static_cast<Eigen::Index>(i)) = v[i].get<double>();
  }
  return out;
}
}  // namespace

Result<Eigen::VectorXd> getVector(const Json& obj, std::string_view key, std::string_view path, Eigen::Index size) {
  const Json* v = findMember(obj, key);
  if (!v) return fieldError(path, key, "missing");
  return toVector(*v, path, key, size);
}

Result<Eigen::MatrixXd> getMatrix(const Json& obj, std::string_view key, std::string_view path, Eigen::Index rows,
                                  Eigen::Index cols) {
  const Json* v = findMember(obj, key);
  if (!v) return fieldError(path, key, "missing");
  if (!v->is_array()) return fieldError(path, key, "expected an array of rows");
  const Eigen::Index n = static_cast<Eigen::Index>(v->size());
  if (rows >= 0 && n != rows)
    return fieldError(path, key, "expected " + std::to_string(rows) + " rows, found " + std::to_string(n));
  if (n == 0) return Eigen::MatrixXd(0, cols >= 0 ? cols : 0);
  Eigen::MatrixXd out;
  for (Eigen::Index r = 0; r < n; ++r) {
    const std::string row_key = std::string(key) + "[" + std::to_string(r) + "]";
    Result<Eigen::VectorXd> row =
        toVector((*v)[static_cast<std::size_t>(r)], path, row_key, cols >= 0 ? cols : (r ? out.cols() : -1));
    if (!row) return Error(row.status(), row.message());
    if (r == 0) out.resize(n, row->size());
    out.row(r) = row->transpose();
  }
  return out;
}

}  // namespace detail
}  // namespace kinojgm
