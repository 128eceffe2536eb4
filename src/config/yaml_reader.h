#pragma once

// Private helper of the config module: typed access to a yaml-cpp document that remembers the file
// name and the key path of every value, so each error says where and what was expected, e.g.
//   "rig.yaml:14:16: modules[1].T_imu_cam: expected a 4x4 matrix (...), got a string 'abc'".

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <Eigen/Core>

#include "vinsm/core/geometry.h"

namespace vinsm::config_internal {

/// Max |R^T R - I| entry and |det R - 1| accepted for rotation blocks: calibration files print
/// 6+ decimals, which leaves errors of a few 1e-6.
constexpr double kRotationTolerance = 1e-5;

/// Parses YAML text; a syntax error becomes vinsm::Error "file:line:column: YAML syntax error:
/// ...". An OpenCV-style first line `%YAML:1.0` (EuRoC sensor.yaml) is removed before parsing.
YAML::Node ParseYamlText(const std::string& text, const std::string& file);
/// Reads a whole file; throws vinsm::Error naming it when it cannot be opened.
std::string ReadTextFile(const std::string& path);

/// One YAML node with its file and key path.
class YamlValue {
 public:
  YamlValue(YAML::Node node, std::string file, std::string path);

  const YAML::Node& node() const { return node_; }
  const std::string& path() const { return path_; }
  const std::string& file() const { return file_; }
  /// "file:line:col: path" (line omitted when yaml-cpp has no mark, path omitted at the root).
  std::string Where() const;
  /// Throws vinsm::Error "<Where()>: expected <expectation>, got <description of the node>".
  [[noreturn]] void Fail(const std::string& expectation) const;
  /// Throws vinsm::Error "<Where()>: <message>".
  [[noreturn]] void FailMessage(const std::string& message) const;

  bool IsMap() const { return node_.IsMap(); }
  bool IsList() const { return node_.IsSequence(); }
  bool IsNull() const { return node_.IsNull(); }

  /// A finite number.
  double AsDouble() const;
  int AsInt() const;
  bool AsBool() const;
  /// A scalar (numbers are accepted as their text); null is rejected.
  std::string AsString() const;
  /// A list of finite numbers; `expected_size` < 0 accepts any length. `hint` names the
  /// elements in the message, e.g. "[fx, fy, cx, cy]".
  std::vector<double> AsDoubleList(int expected_size = -1, const std::string& hint = "") const;
  /// A list of 4 lists of 4 numbers or a flat list of 16 numbers (row-major).
  Eigen::Matrix4d AsMatrix4() const;
  /// A rigid transform read by AsMatrix4: last row 0 0 0 1 and an orthonormal rotation block
  /// (to kRotationTolerance; the quaternion is re-normalised).
  Pose3 AsRigidTransform() const;
  /// Checks that T (read from this node) is a rigid transform, see AsRigidTransform.
  Pose3 ToRigidTransform(const Eigen::Matrix4d& T) const;

  /// Element i of a list.
  YamlValue At(std::size_t i) const;
  std::size_t size() const { return node_.size(); }

 private:
  YAML::Node node_;
  std::string file_;
  std::string path_;
};

/// A YAML map whose keys are checked against a list of valid keys on construction: unknown and
/// duplicate keys are errors naming the key and listing the valid ones.
class YamlMap {
 public:
  /// `valid_keys` empty: any key is accepted (foreign formats such as Kalibr or EuRoC files).
  YamlMap(const YamlValue& value, std::vector<std::string> valid_keys);

  const YamlValue& value() const { return value_; }
  bool Has(const std::string& key) const;
  /// The value of a key that must be present ("missing required key ..." otherwise).
  YamlValue Required(const std::string& key) const;
  std::optional<YamlValue> Optional(const std::string& key) const;

  // Overwrite *out only when the key is present; the struct default stays otherwise.
  void Read(const std::string& key, double* out) const;
  void Read(const std::string& key, int* out) const;
  void Read(const std::string& key, bool* out) const;
  void Read(const std::string& key, std::string* out) const;

 private:
  std::string ChildPath(const std::string& key) const;

  YamlValue value_;
  std::vector<std::string> valid_keys_;
};

/// `message` with control characters escaped (newline as \\n, others as \\xNN): errors are
/// printed as one line (core/error.h), but keys, strings and yaml-cpp's messages quote the input,
/// which may contain any byte.
std::string OneLine(const std::string& message);

/// Formats a double so that parsing the text gives back the same value (shortest form).
std::string FormatDouble(double v);
/// Double-quoted YAML string with escapes.
std::string QuoteString(const std::string& s);

}  // namespace vinsm::config_internal
