#include "json.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <system_error>

namespace kinojgm {
namespace detail {

const JsonValue* JsonValue::find(std::string_view key) const {
  if (type != Type::kObject) return nullptr;
  for (const auto& kv : object)
    if (kv.first == key) return &kv.second;
  return nullptr;
}

namespace {

constexpr int kMaxDepth = 64;

class Parser {
 public:
  explicit Parser(std::string_view t) : t_(t) {}

  Result<JsonValue> document() {
    // Every comma outside a string separates two values, so more than
    // kMaxJsonValues - 1 of them prove the limit is exceeded: refuse before parsing
    // (and allocating) anything. The count during the parse is the exact check.
    std::size_t commas = 0;
    bool in_string = false;
    for (std::size_t i = 0; i < t_.size(); ++i) {
      const char c = t_[i];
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
    if (commas >= kMaxJsonValues) {
      fail("more than " + std::to_string(kMaxJsonValues) + " values (the model-file limit)");
      return failure();
    }
    JsonValue v;
    if (!value(&v, 0)) return failure();
    skipSpace();
    if (pos_ != t_.size()) {
      fail("unexpected text after the JSON value");
      return failure();
    }
    return v;
  }

 private:
  Error failure() const {
    // Position of the error as line and column (1-based).
    std::size_t line = 1, col = 1;
    for (std::size_t i = 0; i < err_pos_ && i < t_.size(); ++i) {
      if (t_[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    return Error(Status::kParseError,
                 "line " + std::to_string(line) + ", column " + std::to_string(col) + ": " + err_);
  }

  bool fail(std::string m) {
    if (err_.empty()) {
      err_ = std::move(m);
      err_pos_ = pos_;
    }
    return false;
  }

  void skipSpace() {
    while (pos_ < t_.size() && (t_[pos_] == ' ' || t_[pos_] == '\t' || t_[pos_] == '\n' || t_[pos_] == '\r')) ++pos_;
  }

  bool literal(std::string_view word) {
    if (t_.substr(pos_, word.size()) != word) return fail("invalid literal");
    pos_ += word.size();
    return true;
  }

  bool value(JsonValue* v, int depth) {
    if (depth > kMaxDepth) return fail("nesting deeper than 64");
    if (++values_ > kMaxJsonValues)
      return fail("more than " + std::to_string(kMaxJsonValues) + " values (the model-file limit)");
    skipSpace();
    if (pos_ >= t_.size()) return fail("unexpected end of input");
    const char c = t_[pos_];
    switch (c) {
      case '{': return object(v, depth);
      case '[': return array(v, depth);
      case '"':
        v->type = JsonValue::Type::kString;
        return string(&v->string);
      case 't':
        v->type = JsonValue::Type::kBool;
        v->boolean = true;
        return literal("true");
      case 'f':
        v->type = JsonValue::Type::kBool;
        v->boolean = false;
        return literal("false");
      case 'n':
        v->type = JsonValue::Type::kNull;
        return literal("null");
      default:
        if (c == '-' || (c >= '0' && c <= '9')) {
          v->type = JsonValue::Type::kNumber;
          return number(&v->number);
        }
        return fail(std::string("unexpected character '") + c + "'");
    }
  }

  bool object(JsonValue* v, int depth) {
    v->type = JsonValue::Type::kObject;
    ++pos_;  // '{'
    skipSpace();
    if (pos_ < t_.size() && t_[pos_] == '}') {
      ++pos_;
      return true;
    }
    for (;;) {
      skipSpace();
      if (pos_ >= t_.size()) return fail("unexpected end of input in an object");
      if (t_[pos_] != '"') return fail("expected a member name");
      std::string key;
      if (!string(&key)) return false;
      skipSpace();
      if (pos_ >= t_.size() || t_[pos_] != ':') return fail("expected ':'");
      ++pos_;
      JsonValue member;
      if (!value(&member, depth + 1)) return false;
      v->object.emplace_back(std::move(key), std::move(member));
      skipSpace();
      if (pos_ >= t_.size()) return fail("unexpected end of input in an object");
      if (t_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (t_[pos_] == '}') {
        ++pos_;
        return true;
      }
      return fail("expected ',' or '}'");
    }
  }

  bool array(JsonValue* v, int depth) {
    v->type = JsonValue::Type::kArray;
    ++pos_;  // '['
    skipSpace();
    if (pos_ < t_.size() && t_[pos_] == ']') {
      ++pos_;
      return true;
    }
    for (;;) {
      JsonValue element;
      if (!value(&element, depth + 1)) return false;
      v->array.push_back(std::move(element));
      skipSpace();
      if (pos_ >= t_.size()) return fail("unexpected end of input in an array");
      if (t_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (t_[pos_] == ']') {
        ++pos_;
        return true;
      }
      return fail("expected ',' or ']'");
    }
  }

  static int hexDigit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }

  bool hex4(std::uint32_t* u) {
    if (pos_ + 4 > t_.size()) return fail("truncated \\u escape");
    *u = 0;
    for (int i = 0; i < 4; ++i) {
      const int h = hexDigit(t_[pos_ + static_cast<std::size_t>(i)]);
      if (h < 0) return fail("invalid \\u escape");
      *u = (*u << 4) | static_cast<std::uint32_t>(h);
    }
    pos_ += 4;
    return true;
  }

  static void appendUtf8(std::string* s, std::uint32_t cp) {
    if (cp < 0x80) {
      s->push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      s->push_back(static_cast<char>(0xC0 | (cp >> 6)));
      s->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else if (cp < 0x10000) {
      s->push_back(static_cast<char>(0xE0 | (cp >> 12)));
      s->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      s->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else {
      s->push_back(static_cast<char>(0xF0 | (cp >> 18)));
      s->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
      s->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      s->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    }
  }

  bool string(std::string* out) {
    ++pos_;  // '"'
    for (;;) {
      if (pos_ >= t_.size()) return fail("unterminated string");
      const char c = t_[pos_++];
      if (c == '"') return true;
      if (static_cast<unsigned char>(c) < 0x20) return fail("control character in a string");
      if (c != '\\') {
        out->push_back(c);
        continue;
      }
      if (pos_ >= t_.size()) return fail("unterminated string");
      const char e = t_[pos_++];
      switch (e) {
        case '"': out->push_back('"'); break;
        case '\\': out->push_back('\\'); break;
        case '/': out->push_back('/'); break;
        case 'b': out->push_back('\b'); break;
        case 'f': out->push_back('\f'); break;
        case 'n': out->push_back('\n'); break;
        case 'r': out->push_back('\r'); break;
        case 't': out->push_back('\t'); break;
        case 'u': {
          std::uint32_t u = 0;
          if (!hex4(&u)) return false;
          if (u >= 0xD800 && u <= 0xDBFF) {  // A surrogate pair.
            if (t_.substr(pos_, 2) != "\\u") return fail("unpaired surrogate");
            pos_ += 2;
            std::uint32_t lo = 0;
            if (!hex4(&lo)) return false;
            if (lo < 0xDC00 || lo > 0xDFFF) return fail("invalid surrogate pair");
            u = 0x10000 + ((u - 0xD800) << 10) + (lo - 0xDC00);
          } else if (u >= 0xDC00 && u <= 0xDFFF) {
            return fail("unpaired surrogate");
          }
          appendUtf8(out, u);
          break;
        }
        default: return fail("invalid escape");
      }
    }
  }

  bool number(double* out) {
    // Strict JSON grammar first: -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?
    const std::size_t start = pos_;
    auto digits = [&] {
      const std::size_t s = pos_;
      while (pos_ < t_.size() && t_[pos_] >= '0' && t_[pos_] <= '9') ++pos_;
      return pos_ - s;
    };
    if (t_[pos_] == '-') ++pos_;
    if (pos_ >= t_.size()) return fail("truncated number");
    if (t_[pos_] == '0') {
      ++pos_;
    } else if (digits() == 0) {
      return fail("invalid number");
    }
    if (pos_ < t_.size() && t_[pos_] == '.') {
      ++pos_;
      if (digits() == 0) return fail("invalid number");
    }
    if (pos_ < t_.size() && (t_[pos_] == 'e' || t_[pos_] == 'E')) {
      ++pos_;
      if (pos_ < t_.size() && (t_[pos_] == '+' || t_[pos_] == '-')) ++pos_;
      if (digits() == 0) return fail("invalid number");
    }
    const DecimalParse r = parseDecimal(t_.data() + start, t_.data() + pos_, out);
    if (r == DecimalParse::kOverflow) {
      pos_ = start;
      return fail("number out of range");
    }
    if (r != DecimalParse::kOk) {
      pos_ = start;
      return fail("invalid number");
    }
    return true;
  }

  std::string_view t_;
  std::size_t pos_{0};
  std::size_t values_{0};
  std::string err_;
  std::size_t err_pos_{0};
};

Error fieldError(std::string_view path, std::string_view key, const std::string& what) {
  std::string p(path);
  if (!p.empty()) p += '.';
  p += key;
  return Error(Status::kParseError, p + ": " + what);
}

}  // namespace

Result<JsonValue> parseJson(std::string_view text) { return Parser(text).document(); }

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

void appendNumber(std::string* out, double x) {
  char buf[64];
  const std::to_chars_result r = std::to_chars(buf, buf + sizeof(buf), x);
  out->append(buf, r.ptr);
}

void appendString(std::string* out, std::string_view s) {
  out->push_back('"');
  for (const char c : s) {
    switch (c) {
      case '"': *out += "\\\""; break;
      case '\\': *out += "\\\\"; break;
      case '\n': *out += "\\n"; break;
      case '\r': *out += "\\r"; break;
      case '\t': *out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          static const char* hex = "0123456789abcdef";
          *out += "\\u00";
          out->push_back(hex[(c >> 4) & 0xF]);
          out->push_back(hex[c & 0xF]);
        } else {
          out->push_back(c);
        }
    }
  }
  out->push_back('"');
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

Result<double> getNumber(const JsonValue& obj, std::string_view key, std::string_view path) {
  const JsonValue* v = obj.find(key);
  if (!v) return fieldError(path, key, "missing");
  if (v->type != JsonValue::Type::kNumber) return fieldError(path, key, "expected a number");
  return v->number;
}

Result<std::string> getString(const JsonValue& obj, std::string_view key, std::string_view path) {
  const JsonValue* v = obj.find(key);
  if (!v) return fieldError(path, key, "missing");
  if (v->type != JsonValue::Type::kString) return fieldError(path, key, "expected a string");
  return v->string;
}

namespace {
Result<Eigen::VectorXd> toVector(const JsonValue& v, std::string_view path, std::string_view key, Eigen::Index size) {
  if (v.type != JsonValue::Type::kArray) return fieldError(path, key, "expected an array of numbers");
  if (size >= 0 && static_cast<Eigen::Index>(v.array.size()) != size)
    return fieldError(path, key, "expected " + std::to_string(size) + " numbers, found " + std::to_string(v.array.size()));
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.array.size()));
  for (std::size_t i = 0; i < v.array.size(); ++i) {
    if (v.array[i].type != JsonValue::Type::kNumber)
      return fieldError(path, key, "element " + std::to_string(i) + " is not a number");
    out(static_cast<Eigen::Index>(i)) = v.array[i].number;
  }
  return out;
}
}  // namespace

Result<Eigen::VectorXd> getVector(const JsonValue& obj, std::string_view key, std::string_view path,
                                  Eigen::Index size) {
  const JsonValue* v = obj.find(key);
  if (!v) return fieldError(path, key, "missing");
  return toVector(*v, path, key, size);
}

Result<Eigen::MatrixXd> getMatrix(const JsonValue& obj, std::string_view key, std::string_view path,
                                  Eigen::Index rows, Eigen::Index cols) {
  const JsonValue* v = obj.find(key);
  if (!v) return fieldError(path, key, "missing");
  if (v->type != JsonValue::Type::kArray) return fieldError(path, key, "expected an array of rows");
  const Eigen::Index n = static_cast<Eigen::Index>(v->array.size());
  if (rows >= 0 && n != rows)
    return fieldError(path, key, "expected " + std::to_string(rows) + " rows, found " + std::to_string(n));
  if (n == 0) return Eigen::MatrixXd(0, cols >= 0 ? cols : 0);
  Eigen::MatrixXd out;
  for (Eigen::Index r = 0; r < n; ++r) {
    const std::string row_key = std::string(key) + "[" + std::to_string(r) + "]";
    Result<Eigen::VectorXd> row = toVector(v->array[static_cast<std::size_t>(r)], path, row_key, cols >= 0 ? cols : (r ? out.cols() : -1));
    if (!row) return Error(row.status(), row.message());
    if (r == 0) out.resize(n, row->size());
    out.row(r) = row->transpose();
  }
  return out;
}

}  // namespace detail
}  // namespace kinojgm
