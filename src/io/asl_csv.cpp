// CSV readers of the ASL/EuRoC folder format (imuN, camN and state_groundtruth_estimate0).

#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "csv.h"
#include "vinsm/io/asl.h"

namespace vinsm {
namespace {

void Warn(Diagnostics* diag, const char* kind, const std::string& path, std::size_t line,
          const std::string& what) {
  if (diag) diag->Warn(kind, csv::Where(path, line) + what);
}

// Reports a failed numeric row; `names` labels the columns for the message.
void WarnRow(Diagnostics* diag, csv::RowStatus status, const std::string& path, std::size_t line,
             const std::vector<std::string_view>& fields, std::size_t expected,
             std::size_t bad_field, const char* const* names) {
  std::string what;
  switch (status) {
    case csv::RowStatus::kTruncated:
    case csv::RowStatus::kExtraFields:
      what = "expected " + std::to_string(expected) + " fields, got " +
             std::to_string(fields.size()) + "; row skipped";
      break;
    case csv::RowStatus::kBadNumber:
      what = std::string("column ") + names[bad_field] + ": cannot parse '" +
             std::string(fields[bad_field]) + "' as a number; row skipped";
      break;
    case csv::RowStatus::kNonFinite:
      what = std::string("column ") + names[bad_field] + ": non-finite value '" +
             std::string(fields[bad_field]) + "'; row skipped";
      break;
    case csv::RowStatus::kOk:
      return;
  }
  Warn(diag, csv::RowStatusKind(status), path, line, what);
}

// Accepts `t_ns` if it is strictly after the last accepted stamp, else warns.
bool AcceptStamp(Diagnostics* diag, const std::string& path, std::size_t line, std::int64_t t_ns,
                 bool have_last, std::int64_t last_t_ns) {
  if (!have_last || t_ns > last_t_ns) return true;
  Warn(diag, "non_monotonic_time", path, line,
       "timestamp " + std::to_string(t_ns) + " ns is not after the previous row's " +
           std::to_string(last_t_ns) + " ns; row skipped");
  return false;
}

// Shared loop for the all-numeric files: calls `emit(t_ns, values, line)` for each good row;
// `emit` returns false when it rejects the row for a reason of its own.
template <std::size_t N, typename Emit>
void ReadStampedRows(const std::string& path, std::string_view text, const char* const* names,
                     Diagnostics* diag, Emit emit) {
  csv::LineReader reader(text);
  std::vector<std::string_view> fields;
  fields.reserve(N + 2);
  std::string_view line;
  double values[N];
  std::int64_t last_t_ns = 0;
  bool have_last = false;
  while (reader.Next(&line)) {
    csv::Split(line, ',', &fields);
    std::int64_t t_ns = 0;
    std::size_t bad_field = 0;
    const csv::RowStatus status = csv::ParseStampedRow(fields, &t_ns, values, N, &bad_field);
    if (status != csv::RowStatus::kOk) {
      WarnRow(diag, status, path, reader.line_number(), fields, N + 1, bad_field, names);
      continue;
    }
    if (!AcceptStamp(diag, path, reader.line_number(), t_ns, have_last, last_t_ns)) continue;
    if (!emit(t_ns, values, reader.line_number())) continue;
    have_last = true;
    last_t_ns = t_ns;
  }
}

constexpr const char* kImuColumns[] = {"timestamp", "w_x", "w_y", "w_z", "a_x", "a_y", "a_z"};
constexpr const char* kGroundTruthColumns[] = {
    "timestamp", "p_x", "p_y",   "p_z",   "q_w",   "q_x",   "q_y",   "q_z",  "v_x",
    "v_y",       "v_z", "b_w_x", "b_w_y", "b_w_z", "b_a_x", "b_a_y", "b_a_z"};

// Ground-truth quaternions are printed with few digits, so they are only roughly unit; a norm
// far from 1 means a broken row rather than rounding.
constexpr double kQuaternionNormTolerance = 0.01;

}  // namespace

std::vector<ImuSample> ReadAslImu(const std::string& csv_path, Diagnostics* diag) {
  const std::string text = csv::ReadFile(csv_path, "IMU data");
  std::vector<ImuSample> samples;
  samples.reserve(csv::CountLines(text));
  ReadStampedRows<6>(csv_path, text, kImuColumns, diag,
                     [&](std::int64_t t_ns, const double* v, std::size_t) {
                       ImuSample& s = samples.emplace_back();
                       s.t_ns = t_ns;
                       s.gyro = Eigen::Vector3d(v[0], v[1], v[2]);
                       s.accel = Eigen::Vector3d(v[3], v[4], v[5]);
                       return true;
                     });
  return samples;
}

std::vector<GroundTruthState> ReadAslGroundTruth(const std::string& csv_path, Diagnostics* diag) {
  const std::string text = csv::ReadFile(csv_path, "ground truth");
  std::vector<GroundTruthState> states;
  states.reserve(csv::CountLines(text));
  ReadStampedRows<16>(
      csv_path, text, kGroundTruthColumns, diag,
      [&](std::int64_t t_ns, const double* v, std::size_t line) {
        const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
        if (std::abs(q.norm() - 1.0) > kQuaternionNormTolerance) {
          Warn(diag, "bad_quaternion", csv_path, line,
               "quaternion norm " + std::to_string(q.norm()) + " is not 1; row skipped");
          return false;
        }
        GroundTruthState& s = states.emplace_back();
        s.t_ns = t_ns;
        s.T_w_b = Pose3(q, Eigen::Vector3d(v[0], v[1], v[2]));
        s.v_w = Eigen::Vector3d(v[7], v[8], v[9]);
        s.b_g = Eigen::Vector3d(v[10], v[11], v[12]);
        s.b_a = Eigen::Vector3d(v[13], v[14], v[15]);
        return true;
      });
  return states;
}

std::vector<ImageEntry> ReadAslImageList(const std::string& csv_path, Diagnostics* diag) {
  const std::string text = csv::ReadFile(csv_path, "image list");
  std::vector<ImageEntry> entries;
  entries.reserve(csv::CountLines(text));
  csv::LineReader reader(text);
  std::vector<std::string_view> fields;
  std::string_view line;
  std::int64_t last_t_ns = 0;
  bool have_last = false;
  while (reader.Next(&line)) {
    const std::size_t n = reader.line_number();
    csv::Split(line, ',', &fields);
    if (fields.size() != 2) {
      const auto status =
          fields.size() < 2 ? csv::RowStatus::kTruncated : csv::RowStatus::kExtraFields;
      Warn(diag, csv::RowStatusKind(status), csv_path, n,
           "expected 2 fields (timestamp, filename), got " + std::to_string(fields.size()) +
               "; row skipped");
      continue;
    }
    std::int64_t t_ns = 0;
    if (!csv::ParseInt64(fields[0], &t_ns)) {
      Warn(diag, "bad_number", csv_path, n,
           "column timestamp: cannot parse '" + std::string(fields[0]) +
               "' as an integer; row skipped");
      continue;
    }
    if (fields[1].empty()) {
      Warn(diag, "truncated_row", csv_path, n, "empty filename; row skipped");
      continue;
    }
    if (!AcceptStamp(diag, csv_path, n, t_ns, have_last, last_t_ns)) continue;
    have_last = true;
    last_t_ns = t_ns;
    entries.push_back({t_ns, std::string(fields[1]), n});
  }
  return entries;
}

}  // namespace vinsm
