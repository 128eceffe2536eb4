#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace vinsm {

/// Minimal streaming JSON (RFC 8259) writer. Commas and indentation are automatic; strings are
/// escaped (quote, backslash, control characters; UTF-8 passes through); doubles are written with
/// %.17g so they read back bit-exactly, and NaN/inf (not representable in JSON) become null.
/// Containers opened with `compact = true` are written on one line (for long numeric arrays).
/// Misuse (a value where a key is required, unbalanced End*) is a programming error (assert).
class JsonWriter {
 public:
  /// indent: spaces per nesting level; 0 writes everything on one line.
  explicit JsonWriter(int indent = 2);

  void BeginObject(bool compact = false);
  void EndObject();
  void BeginArray(bool compact = false);
  void EndArray();
  /// Next member name; must be inside an object and followed by exactly one value.
  void Key(std::string_view key);

  void String(std::string_view value);
  void Double(double value);
  void Int(std::int64_t value);
  void Bool(bool value);
  void Null();
  /// A compact array of doubles.
  void DoubleArray(const double* values, std::size_t count);

  /// The document so far (complete once every container is closed).
  const std::string& str() const { return out_; }
  /// Writes str() plus a final newline to `path`; throws vinsm::Error if it cannot.
  void SaveToFile(const std::string& path) const;

 private:
  struct Level {
    bool is_object = false;
    bool compact = false;
    bool empty = true;
  };
  void BeforeValue();
  void NewLine();
  void Open(char c, bool is_object, bool compact);
  void Close(char c, bool is_object);

  int indent_;
  bool expect_value_ = false;  ///< a key was written and awaits its value
  std::vector<Level> stack_;
  std::string out_;
};

/// Appends `value` to `out` as a quoted, escaped JSON string.
void AppendJsonString(std::string_view value, std::string* out);

}  // namespace vinsm
