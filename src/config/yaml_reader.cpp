#include "yaml_reader.h"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "vinsm/core/error.h"

namespace vinsm::config_internal {
namespace {

std::string Describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing (null)";
  if (node.IsSequence()) return "a list of " + std::to_string(node.size()) + " items";
  if (node.IsMap()) return "a map";
  const std::string text = node.Scalar();
  double d = 0.0;
  bool b = false;
  if (YAML::convert<double>::decode(node, d)) return "the number " + text;
  if (YAML::convert<bool>::decode(node, b)) return "the boolean " + text;
  constexpr std::size_t kMaxShown = 40;
  if (text.size() > kMaxShown) return "a string '" + text.substr(0, kMaxShown) + "...'";
  return "a string '" + text + "'";
}

// yaml-cpp reports tab indentation as some other error ("illegal map value", ...): name the
// tab when a line up to the failing one is indented with one.
std::string TabHint(const std::string& text, int error_line) {
  int line = 0;
  std::size_t start = 0;
  while (start < text.size() && line <= error_line) {
    std::size_t i = start;
    bool tab = false;
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) tab |= text[i++] == '\t';
    const bool content = i < text.size() && text[i] != '\n' && text[i] != '\r' && text[i] != '#';
    if (tab && content) {
      return " (line " + std::to_string(line + 1) +
             " is indented with a tab; YAML indentation must use spaces)";
    }
    const std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) break;
    start = nl + 1;
    ++line;
  }
  return "";
}

// 1-based line where a second YAML document's content starts, 0 if there is none. Document
// markers ('---', '...') are only valid at the start of a line (YAML 1.2, c-forbidden), so a
// line scan finds them; empty trailing documents are harmless and allowed.
int SecondDocumentLine(const std::string& text) {
  bool content = false;  // the first document has content
  bool ended = false;    // a marker followed that content
  int line = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string_view l(text.data() + start, end - start);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    start = end + 1;
    ++line;
    const bool marker = (l.rfind("---", 0) == 0 || l.rfind("...", 0) == 0) &&
                        (l.size() == 3 || l[3] == ' ' || l[3] == '\t');
    std::string_view rest = marker ? l.substr(3) : l;
    while (!rest.empty() && (rest.front() == ' ' || rest.front() == '\t')) rest.remove_prefix(1);
    const bool has_content = !rest.empty() && rest.front() != '#' && !(!content && rest[0] == '%');
    if (marker && content) ended = true;
    if (!has_content) continue;
    if (ended) return line;
    content = true;
  }
  return 0;
}

std::string JoinKeys(const std::vector<std::string>& keys) {
  std::string out;
  for (const auto& k : keys) {
    if (!out.empty()) out += ", ";
    out += k;
  }
  return out;
}

}  // namespace

YAML::Node ParseYamlText(const std::string& text, const std::string& file) {
  std::string body = text;
  // EuRoC files begin with OpenCV's "%YAML:1.0", which is not standard YAML ("%YAML 1.0") and
  // not a version yaml-cpp promises to accept. Blank it, keeping the newline so line numbers in
  // messages still match the file.
  if (body.rfind("%YAML:", 0) == 0) body.replace(0, body.find('\n'), "");
  YAML::Node root;
  try {
    root = YAML::Load(body);
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << file;
    if (!e.mark.is_null()) os << ":" << e.mark.line + 1 << ":" << e.mark.column + 1;
    os << ": YAML syntax error: " << e.msg;
    if (!e.mark.is_null()) os << TabHint(body, e.mark.line);
    throw Error(OneLine(os.str()));
  }
  // YAML::Load reads the first document only, dropping every key after a '---' line silently.
  // (YAML::LoadAll would tell, but loops forever on some malformed input: found by fuzzing.)
  if (const int line = SecondDocumentLine(body)) {
    throw Error(OneLine(file + ":" + std::to_string(line) +
                        ":1: expected one YAML document, got another one here (a line '---' or "
                        "'...' ends the first; remove it)"));
  }
  return root;
}

std::string ReadTextFile(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw Error(OneLine(path + ": is a directory, expected a YAML file"));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw Error(OneLine(path + (std::filesystem::exists(path, ec)
                                    ? ": cannot open file (no read permission?)"
                                    : ": file not found")));
  }
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

YamlValue::YamlValue(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {}

std::string YamlValue::Where() const {
  std::ostringstream os;
  os << file_;
  const YAML::Mark mark = node_.IsDefined() ? node_.Mark() : YAML::Mark::null_mark();
  if (!mark.is_null()) os << ":" << mark.line + 1 << ":" << mark.column + 1;
  if (!path_.empty()) os << ": " << path_;
  return os.str();
}

void YamlValue::Fail(const std::string& expectation) const {
  throw Error(OneLine(Where() + ": expected " + expectation + ", got " + Describe(node_)));
}

void YamlValue::FailMessage(const std::string& message) const {
  throw Error(OneLine(Where() + ": " + message));
}

double YamlValue::AsDouble() const {
  double v = 0.0;
  if (!node_.IsScalar() || !YAML::convert<double>::decode(node_, v)) Fail("a number");
  if (!std::isfinite(v)) Fail("a finite number");
  return v;
}

int YamlValue::AsInt() const {
  int v = 0;
  if (!node_.IsScalar() || !YAML::convert<int>::decode(node_, v)) Fail("an integer");
  return v;
}

bool YamlValue::AsBool() const {
  bool v = false;
  if (!node_.IsScalar() || !YAML::convert<bool>::decode(node_, v)) Fail("true or false");
  return v;
}

std::string YamlValue::AsString() const {
  if (!node_.IsScalar()) Fail("a string");
  return node_.Scalar();
}

std::vector<double> YamlValue::AsDoubleList(int expected_size, const std::string& hint) const {
  std::string what = expected_size < 0 ? std::string("a list of numbers")
                                       : "a list of " + std::to_string(expected_size) + " numbers";
  if (!hint.empty()) what += " " + hint;
  if (!node_.IsSequence()) Fail(what);
  if (expected_size >= 0 && node_.size() != static_cast<std::size_t>(expected_size)) Fail(what);
  std::vector<double> out;
  out.reserve(node_.size());
  for (std::size_t i = 0; i < node_.size(); ++i) {
    const YamlValue item = At(i);
    double v = 0.0;
    if (!item.node().IsScalar() || !YAML::convert<double>::decode(item.node(), v) ||
        !std::isfinite(v)) {
      item.Fail("a finite number (element of " + what + ")");
    }
    out.push_back(v);
  }
  return out;
}

Eigen::Matrix4d YamlValue::AsMatrix4() const {
  const char* what = "a 4x4 matrix (list of 4 lists of 4 numbers or 16 numbers)";
  if (!node_.IsSequence()) Fail(what);
  Eigen::Matrix4d T;
  if (node_.size() == 16) {
    const std::vector<double> v = AsDoubleList(16);
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) T(r, c) = v[static_cast<std::size_t>(4 * r + c)];
    }
    return T;
  }
  if (node_.size() != 4) Fail(what);
  for (std::size_t r = 0; r < 4; ++r) {
    const YamlValue row = At(r);
    if (!row.IsList() || row.size() != 4) row.Fail(std::string("a row of 4 numbers of ") + what);
    const std::vector<double> v = row.AsDoubleList(4);
    for (std::size_t c = 0; c < 4; ++c) T(static_cast<int>(r), static_cast<int>(c)) = v[c];
  }
  return T;
}

Pose3 YamlValue::AsRigidTransform() const { return ToRigidTransform(AsMatrix4()); }

Pose3 YamlValue::ToRigidTransform(const Eigen::Matrix4d& T) const {
  const Eigen::RowVector4d last_row = T.row(3);
  if ((last_row - Eigen::RowVector4d(0.0, 0.0, 0.0, 1.0)).cwiseAbs().maxCoeff() > 1e-9) {
    std::ostringstream os;
    os << "expected a 4x4 rigid transform (last row must be 0 0 0 1), got last row " << last_row;
    FailMessage(os.str());
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  if (!IsRotationMatrix(R, kRotationTolerance)) {
    std::ostringstream os;
    os << "expected a 4x4 rigid transform (rotation part not orthonormal: max |R^T R - I| = "
       << (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff()
       << ", det R = " << R.determinant() << ", tolerance " << kRotationTolerance << ")";
    FailMessage(os.str());
  }
  return Pose3::FromMatrix(T);
}

YamlValue YamlValue::At(std::size_t i) const {
  return YamlValue(node_[i], file_, path_ + "[" + std::to_string(i) + "]");
}

YamlMap::YamlMap(const YamlValue& value, std::vector<std::string> valid_keys)
    : value_(value), valid_keys_(std::move(valid_keys)) {
  if (!value_.IsMap()) value_.Fail("a map of keys");
  std::set<std::string> seen;
  for (const auto& kv : value_.node()) {
    const YamlValue key(kv.first, value_.file(), value_.path());
    if (!kv.first.IsScalar()) key.Fail("a plain key");
    const std::string name = kv.first.Scalar();
    const YamlValue child(kv.first, value_.file(), ChildPath(name));
    if (!seen.insert(name).second) child.FailMessage("duplicate key '" + name + "'");
    if (!valid_keys_.empty() &&
        std::find(valid_keys_.begin(), valid_keys_.end(), name) == valid_keys_.end()) {
      child.FailMessage("unknown key '" + name + "' (valid keys: " + JoinKeys(valid_keys_) + ")");
    }
  }
}

bool YamlMap::Has(const std::string& key) const { return value_.node()[key].IsDefined(); }

YamlValue YamlMap::Required(const std::string& key) const {
  assert(valid_keys_.empty() ||
         std::find(valid_keys_.begin(), valid_keys_.end(), key) != valid_keys_.end());
  if (!Has(key)) value_.FailMessage("missing required key '" + key + "'");
  return YamlValue(value_.node()[key], value_.file(), ChildPath(key));
}

std::optional<YamlValue> YamlMap::Optional(const std::string& key) const {
  if (!Has(key)) return std::nullopt;
  return Required(key);
}

void YamlMap::Read(const std::string& key, double* out) const {
  if (const auto v = Optional(key)) *out = v->AsDouble();
}
void YamlMap::Read(const std::string& key, int* out) const {
  if (const auto v = Optional(key)) *out = v->AsInt();
}
void YamlMap::Read(const std::string& key, bool* out) const {
  if (const auto v = Optional(key)) *out = v->AsBool();
}
void YamlMap::Read(const std::string& key, std::string* out) const {
  if (const auto v = Optional(key)) *out = v->AsString();
}

std::string YamlMap::ChildPath(const std::string& key) const {
  return value_.path().empty() ? key : value_.path() + "." + key;
}

std::string OneLine(const std::string& message) {
  std::string out;
  out.reserve(message.size());
  for (const char c : message) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (u < 0x20 || u == 0x7f) {
      out += fmt::format("\\x{:02x}", u);
    } else {
      out += c;
    }
  }
  return out;
}

std::string FormatDouble(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string QuoteString(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else {
      out += c;
    }
  }
  out += '"';
  return out;
}

}  // namespace vinsm::config_internal
