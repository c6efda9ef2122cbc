#include "datasets/formats/npy.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <map>

#include "common/error.h"
#include "common/io.h"

namespace idm {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the .npy reader assumes a little-endian host");

// The header is a Python dict literal: {'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }
class HeaderParser {
 public:
  HeaderParser(const std::string& text, const std::string& source) : s_(text), source_(source) {}

  struct Value {
    enum Kind { kString, kBool, kTuple } kind = kString;
    std::string str;
    bool flag = false;
    std::vector<int64_t> tuple;
  };

  std::map<std::string, Value> Parse() {
    std::map<std::string, Value> out;
    Expect('{');
    while (true) {
      SkipSpace();
      if (Peek() == '}') break;
      const std::string key = String();
      Expect(':');
      out[key] = ParseValue();
      SkipSpace();
      if (Peek() == ',') ++i_;
    }
    return out;
  }

 private:
  [[noreturn]] void Fail(const std::string& expected) const {
    ThrowInputError(source_, "npy header", expected,
                    "'" + s_ + "' (at character " + std::to_string(i_) + ")");
  }
  void SkipSpace() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  char Peek() {
    SkipSpace();
    return i_ < s_.size() ? s_[i_] : '\0';
  }
  void Expect(char c) {
    if (Peek() != c) Fail(std::string("'") + c + "'");
    ++i_;
  }
  std::string String() {
    const char q = Peek();
    if (q != '\'' && q != '"') Fail("a quoted string");
    const size_t end = s_.find(q, i_ + 1);
    if (end == std::string::npos) Fail("a closing quote");
    std::string v = s_.substr(i_ + 1, end - i_ - 1);
    i_ = end + 1;
    return v;
  }
  Value ParseValue() {
    Value v;
    const char c = Peek();
    if (c == '\'' || c == '"') {
      v.kind = Value::kString;
      v.str = String();
    } else if (s_.compare(i_, 4, "True") == 0 || s_.compare(i_, 5, "False") == 0) {
      v.kind = Value::kBool;
      v.flag = s_[i_] == 'T';
      i_ += v.flag ? 4 : 5;
    } else if (c == '(') {
      v.kind = Value::kTuple;
      ++i_;
      while (Peek() != ')') {
        if (!std::isdigit(static_cast<unsigned char>(Peek()))) Fail("a non-negative integer");
        int64_t n = 0;
        while (i_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[i_]))) {
          n = n * 10 + (s_[i_++] - '0');
          if (n > (int64_t{1} << 48)) Fail("a plausible dimension");
        }
        v.tuple.push_back(n);
        if (Peek() == ',') ++i_;
      }
      ++i_;
    } else {
      Fail("a string, True/False or a tuple");
    }
    return v;
  }

  const std::string& s_;
  const std::string& source_;
  size_t i_ = 0;
};

uint32_t ReadLe(const std::string& b, size_t at, int bytes) {
  uint32_t v = 0;
  for (int k = bytes - 1; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(b[at + k]);
  return v;
}

}  // namespace

int64_t NpyArray::NumElements() const {
  // An empty array may have huge other dimensions (ParseNpy bounds them only when non-empty):
  // their product must not be formed (UBSan, fuzz/fuzz_npy).
  if (std::find(shape.begin(), shape.end(), 0) != shape.end()) return 0;
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

NpyArray ParseNpy(const std::string& bytes, const std::string& source) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) {
    ThrowInputError(source, "magic", "a .npy file (\\x93NUMPY)",
                    bytes.size() < 10 ? std::to_string(bytes.size()) + " bytes" : "other bytes");
  }
  const int major = static_cast<unsigned char>(bytes[6]);
  if (major < 1 || major > 3) {
    ThrowInputError(
        source, "version", "1.0, 2.0 or 3.0",
        std::to_string(major) + "." + std::to_string(static_cast<unsigned char>(bytes[7])));
  }
  const size_t len_bytes = major == 1 ? 2 : 4;
  if (bytes.size() < 8 + len_bytes)
    ThrowInputError(source, "header", "a header length", "truncated");
  const size_t header_len = ReadLe(bytes, 8, static_cast<int>(len_bytes));
  const size_t data_at = 8 + len_bytes + header_len;
  if (bytes.size() < data_at) {
    ThrowInputError(source, "header", std::to_string(header_len) + " header bytes", "truncated");
  }
  const std::string header = bytes.substr(8 + len_bytes, header_len);
  auto dict = HeaderParser(header, source).Parse();
  for (const char* key : {"descr", "fortran_order", "shape"}) {
    if (!dict.count(key))
      ThrowInputError(source, std::string("npy header '") + key + "'", "present", "missing");
  }
  if (dict["descr"].kind != HeaderParser::Value::kString) {
    ThrowInputError(source, "npy header 'descr'", "a dtype string", "another value");
  }
  const std::string descr = dict["descr"].str;
  if (descr != "<f8" && descr != "<f4") {
    ThrowInputError(source, "npy header 'descr'",
                    "'<f8' (float64) or '<f4' (float32), little endian", "'" + descr + "'");
  }
  if (dict["fortran_order"].kind != HeaderParser::Value::kBool || dict["fortran_order"].flag) {
    ThrowInputError(source, "npy header 'fortran_order'", "False (C order)", "True");
  }
  if (dict["shape"].kind != HeaderParser::Value::kTuple) {
    ThrowInputError(source, "npy header 'shape'", "a tuple", "another value");
  }
  NpyArray a;
  a.shape = dict["shape"].tuple;
  const size_t item = descr == "<f8" ? 8 : 4;
  // The element count, multiplied only while it fits in the payload: a shape such as
  // (2**48, 2**48) must not overflow (UBSan, fuzz/fuzz_npy).
  const size_t available = (bytes.size() - data_at) / item;
  const bool empty = std::find(a.shape.begin(), a.shape.end(), 0) != a.shape.end();
  size_t n = empty ? 0 : 1;
  bool fits = true;
  for (size_t i = 0; i < a.shape.size() && !empty && fits; ++i) {
    const size_t d = static_cast<size_t>(a.shape[i]);
    fits = d <= available / n;
    if (fits) n *= d;
  }
  if (!fits || bytes.size() - data_at < n * item) {
    ThrowInputError(
        source, "data",
        (fits ? std::to_string(n * item) + " bytes" : "the payload") + " for shape " +
            [&] {
              std::string s = "(";
              for (size_t i = 0; i < a.shape.size(); ++i)
                s += (i ? ", " : "") + std::to_string(a.shape[i]);
              return s + ")";
            }(),
        std::to_string(bytes.size() - data_at) + " (truncated)");
  }
  a.values.resize(n);
  const char* p = bytes.data() + data_at;
  for (size_t i = 0; i < n; ++i) {
    if (item == 8) {
      std::memcpy(&a.values[i], p + 8 * i, 8);
    } else {
      float f;
      std::memcpy(&f, p + 4 * i, 4);
      a.values[i] = f;
    }
  }
  return a;
}

NpyArray ReadNpy(const std::string& path) { return ParseNpy(ReadTextFile(path), path); }

void WriteNpy(const std::string& path, const std::vector<int64_t>& shape,
              const std::vector<double>& values) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  if (n != static_cast<int64_t>(values.size())) {
    ThrowInputError(path, "values", std::to_string(n) + " values for the shape",
                    std::to_string(values.size()));
  }
  std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (";
  for (size_t i = 0; i < shape.size(); ++i) dict += (i ? ", " : "") + std::to_string(shape[i]);
  dict += shape.size() == 1 ? ",), }" : "), }";
  // NumPy pads the header with spaces to a multiple of 64 bytes, ending with '\n'.
  const size_t total = 10 + dict.size() + 1;
  dict += std::string((64 - total % 64) % 64, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out += '\x01';
  out += '\x00';
  out += static_cast<char>(dict.size() & 0xff);
  out += static_cast<char>((dict.size() >> 8) & 0xff);
  out += dict;
  out.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(double));
  WriteFileAtomic(path, out);
}

}  // namespace idm
