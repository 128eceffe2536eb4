#include "vinsm/io/json_writer.h"

#include <cassert>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>

#include <fmt/format.h>

#include "vinsm/core/error.h"

namespace vinsm {

void AppendJsonString(std::string_view value, std::string* out) {
  out->push_back('"');
  for (const char c : value) {
    switch (c) {
      case '"':
        out->append("\\\"");
        break;
      case '\\':
        out->append("\\\\");
        break;
      case '\b':
        out->append("\\b");
        break;
      case '\f':
        out->append("\\f");
        break;
      case '\n':
        out->append("\\n");
        break;
      case '\r':
        out->append("\\r");
        break;
      case '\t':
        out->append("\\t");
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          fmt::format_to(std::back_inserter(*out), "\\u{:04x}", static_cast<unsigned>(c));
        } else {
          out->push_back(c);
        }
    }
  }
  out->push_back('"');
}

JsonWriter::JsonWriter(int indent) : indent_(indent) {}

void JsonWriter::NewLine() {
  if (indent_ <= 0) return;
  out_.push_back('\n');
  out_.append(stack_.size() * static_cast<std::size_t>(indent_), ' ');
}

void JsonWriter::BeforeValue() {
  if (expect_value_) {
    expect_value_ = false;
    return;
  }
  // A value without a key is only valid at top level (once) or inside an array.
  assert(stack_.empty() ? out_.empty() : !stack_.back().is_object);
  if (stack_.empty()) return;
  Level& level = stack_.back();
  if (!level.empty) out_.push_back(',');
  if (level.compact) {
    if (!level.empty) out_.push_back(' ');
  } else {
    NewLine();
  }
  level.empty = false;
}

void JsonWriter::Key(std::string_view key) {
  assert(!stack_.empty() && stack_.back().is_object && !expect_value_);
  Level& level = stack_.back();
  if (!level.empty) out_.push_back(',');
  if (level.compact) {
    if (!level.empty) out_.push_back(' ');
  } else {
    NewLine();
  }
  level.empty = false;
  AppendJsonString(key, &out_);
  out_.append(indent_ > 0 || level.compact ? ": " : ":");
  expect_value_ = true;
}

void JsonWriter::Open(char c, bool is_object, bool compact) {
  BeforeValue();
  out_.push_back(c);
  // Children of a compact container stay on its line.
  const bool parent_compact = !stack_.empty() && stack_.back().compact;
  stack_.push_back(Level{is_object, compact || parent_compact, true});
}

void JsonWriter::Close(char c, bool is_object) {
  assert(!stack_.empty() && stack_.back().is_object == is_object && !expect_value_);
  (void)is_object;
  const Level level = stack_.back();
  stack_.pop_back();
  if (!level.empty && !level.compact) NewLine();
  out_.push_back(c);
}

void JsonWriter::BeginObject(bool compact) { Open('{', true, compact); }
void JsonWriter::EndObject() { Close('}', true); }
void JsonWriter::BeginArray(bool compact) { Open('[', false, compact); }
void JsonWriter::EndArray() { Close(']', false); }

void JsonWriter::String(std::string_view value) {
  BeforeValue();
  AppendJsonString(value, &out_);
}

void JsonWriter::Double(double value) {
  BeforeValue();
  if (!std::isfinite(value)) {
    out_.append("null");
    return;
  }
  // %.17g (round-trips every double); std::to_chars is several times faster than printf/fmt for
  // a fixed precision, which matters for the per-pose arrays.
  char buf[32];
  const auto result = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::general, 17);
  assert(result.ec == std::errc());
  out_.append(buf, result.ptr);
}

void JsonWriter::Int(std::int64_t value) {
  BeforeValue();
  fmt::format_to(std::back_inserter(out_), "{}", value);
}

void JsonWriter::Bool(bool value) {
  BeforeValue();
  out_.append(value ? "true" : "false");
}

void JsonWriter::Null() {
  BeforeValue();
  out_.append("null");
}

void JsonWriter::DoubleArray(const double* values, std::size_t count) {
  BeginArray(true);
  for (std::size_t i = 0; i < count; ++i) Double(values[i]);
  EndArray();
}

void JsonWriter::SaveToFile(const std::string& path) const {
  assert(stack_.empty());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path + ": cannot open for writing");
  out << out_ << '\n';
  out.close();
  if (!out) throw Error(path + ": write failed");
}

}  // namespace vinsm
