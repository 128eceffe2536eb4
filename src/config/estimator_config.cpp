#include "vinsm/config/estimator_config.h"

#include <cmath>
#include <sstream>
#include <variant>
#include <vector>

#include <fmt/format.h>

#include "vinsm/core/error.h"
#include "yaml_reader.h"

namespace vinsm {

using config_internal::FormatDouble;
using config_internal::YamlMap;
using config_internal::YamlValue;

namespace {

// One key of a section: its name, the struct member and the unit shown by Print. A single table
// per section drives parsing, writing and printing, so the three cannot disagree.
template <class S>
struct Field {
  const char* key;
  std::variant<double S::*, int S::*, bool S::*, std::string S::*> member;
  const char* unit;
};

const std::vector<Field<FrontendOptions>>& FrontendFields() {
  using F = FrontendOptions;
  static const std::vector<Field<F>> fields = {
      {"clahe", &F::clahe, ""},
      {"min_distance_px", &F::min_distance_px, "px"},
      {"quality_level", &F::quality_level, ""},
      {"klt_window_px", &F::klt_window_px, "px"},
      {"klt_pyramid_levels", &F::klt_pyramid_levels, ""},
      {"klt_max_iterations", &F::klt_max_iterations, ""},
      {"klt_epsilon", &F::klt_epsilon, "px"},
      {"fb_check_px", &F::fb_check_px, "px"},
      {"ransac_threshold_px", &F::ransac_threshold_px, "px"},
      {"ransac_confidence", &F::ransac_confidence, ""},
      {"border_px", &F::border_px, "px"},
      {"stereo_max_epipolar_px", &F::stereo_max_epipolar_px, "px"},
      {"depth_edge_ratio", &F::depth_edge_ratio, ""},
  };
  return fields;
}

const std::vector<Field<CoordinatorOptions>>& CoordinatorFields() {
  using C = CoordinatorOptions;
  static const std::vector<Field<C>> fields = {
      {"total_features", &C::total_features, ""},
      {"min_features_per_camera", &C::min_features_per_camera, ""},
      {"exploration_features", &C::exploration_features, ""},
      {"priority_k", &C::priority_k, "1/s"},
      {"priority_dt_tolerance_s", &C::priority_dt_tolerance_s, "s"},
      {"max_starvation_s", &C::max_starvation_s, "s"},
      {"allocation_enabled", &C::allocation_enabled, ""},
      {"priority_enabled", &C::priority_enabled, ""},
      {"near_simultaneous_s", &C::near_simultaneous_s, "s"},
  };
  return fields;
}

const std::vector<Field<BackendOptions>>& BackendFields() {
  using B = BackendOptions;
  static const std::vector<Field<B>> fields = {
      {"window_size", &B::window_size, "frames"},
      {"keyframe_parallax_deg", &B::keyframe_parallax_deg, "deg"},
      {"keyframe_min_tracked", &B::keyframe_min_tracked, ""},
      {"min_observations", &B::min_observations, ""},
      {"solver", &B::solver, ""},
      {"max_solver_iterations", &B::max_solver_iterations, ""},
      {"max_solver_time_s", &B::max_solver_time_s, "s"},
      {"num_threads", &B::num_threads, ""},
      {"reprojection_huber_px", &B::reprojection_huber_px, "px"},
      {"outlier_reprojection_px", &B::outlier_reprojection_px, "px"},
      {"imu_noise_scale", &B::imu_noise_scale, ""},
      {"estimate_extrinsic", &B::estimate_extrinsic, ""},
      {"estimate_td", &B::estimate_td, ""},
      {"calib_min_rotation_rate_deg_s", &B::calib_min_rotation_rate_deg_s, "deg/s"},
      {"calib_min_long_tracks", &B::calib_min_long_tracks, ""},
      {"calib_min_track_length", &B::calib_min_track_length, "frames"},
      {"td_min_feature_speed_px_s", &B::td_min_feature_speed_px_s, "px/s"},
      {"td_max_offset_s", &B::td_max_offset_s, "s"},
      {"depth_gate_m", &B::depth_gate_m, "m"},
      {"init_min_frames", &B::init_min_frames, "frames"},
      {"init_min_inliers", &B::init_min_inliers, ""},
      {"init_min_features", &B::init_min_features, ""},
      {"init_accel_bias_sigma", &B::init_accel_bias_sigma, "m/s^2"},
      {"init_gyro_bias_sigma", &B::init_gyro_bias_sigma, "rad/s"},
      {"init_max_gyro_bias", &B::init_max_gyro_bias, "rad/s"},
      {"init_max_scale_change", &B::init_max_scale_change, ""},
      {"init_max_gravity_change_deg", &B::init_max_gravity_change_deg, "deg"},
      {"init_min_alignment_baseline_m", &B::init_min_alignment_baseline_m, "m"},
      {"rest_window_s", &B::rest_window_s, "s"},
      {"rest_filter_s", &B::rest_filter_s, "s"},
      {"rest_max_accel_deviation", &B::rest_max_accel_deviation, "m/s^2"},
      {"rest_max_gyro_deviation", &B::rest_max_gyro_deviation, "rad/s"},
      {"rest_max_gravity_error", &B::rest_max_gravity_error, "m/s^2"},
      {"rest_max_disparity_px", &B::rest_max_disparity_px, "px"},
      {"rest_min_features", &B::rest_min_features, ""},
      {"static_init", &B::static_init, ""},
      {"zupt", &B::zupt, ""},
      {"zupt_velocity_sigma", &B::zupt_velocity_sigma, "m/s"},
      {"zupt_position_sigma", &B::zupt_position_sigma, "m"},
      {"zupt_rotation_sigma", &B::zupt_rotation_sigma, "rad"},
      {"feature_sigma_px", &B::feature_sigma_px, "px"},
      {"min_depth_m", &B::min_depth_m, "m"},
      {"max_depth_m", &B::max_depth_m, "m"},
      {"min_triangulation_angle_deg", &B::min_triangulation_angle_deg, "deg"},
      {"repropagate_accel_bias", &B::repropagate_accel_bias, "m/s^2"},
      {"repropagate_gyro_bias", &B::repropagate_gyro_bias, "rad/s"},
      {"min_state_interval_s", &B::min_state_interval_s, "s"},
      {"max_imu_interval_s", &B::max_imu_interval_s, "s"},
      {"retime_threshold_s", &B::retime_threshold_s, "s"},
      {"imu_gap_restart_s", &B::imu_gap_restart_s, "s"},
      {"max_dead_reckoning_s", &B::max_dead_reckoning_s, "s"},
      {"failure_max_speed_m_s", &B::failure_max_speed_m_s, "m/s"},
      {"failure_max_accel_bias", &B::failure_max_accel_bias, "m/s^2"},
      {"failure_max_gyro_bias", &B::failure_max_gyro_bias, "rad/s"},
      {"failure_max_jump_m", &B::failure_max_jump_m, "m"},
      {"failure_max_turn_deg", &B::failure_max_turn_deg, "deg"},
      {"failure_max_turn_rate_rad_s", &B::failure_max_turn_rate_rad_s, "rad/s"},
      {"failure_min_features", &B::failure_min_features, ""},
      {"failure_max_starved_s", &B::failure_max_starved_s, "s"},
  };
  return fields;
}

template <class S>
std::vector<std::string> Keys(const std::vector<Field<S>>& fields) {
  std::vector<std::string> keys;
  for (const auto& f : fields) keys.emplace_back(f.key);
  return keys;
}

template <class S>
void ReadSection(const YamlMap& top, const char* name, const std::vector<Field<S>>& fields,
                 S* out) {
  const auto value = top.Optional(name);
  if (!value || value->IsNull()) return;  // an empty section keeps every default
  const YamlMap m(*value, Keys(fields));
  for (const auto& f : fields) {
    std::visit([&](auto member) { m.Read(f.key, &(out->*member)); }, f.member);
  }
}

std::string ValueText(double v) { return FormatDouble(v); }
std::string ValueText(int v) { return std::to_string(v); }
std::string ValueText(bool v) { return v ? "true" : "false"; }
std::string ValueText(const std::string& v) { return v; }

template <class S>
void WriteSection(const char* name, const std::vector<Field<S>>& fields, const S& s,
                  std::ostream& os) {
  os << name << ":\n";
  for (const auto& f : fields) {
    std::visit([&](auto member) { os << "  " << f.key << ": " << ValueText(s.*member) << "\n"; },
               f.member);
  }
}

template <class S>
void PrintSection(const char* name, const std::vector<Field<S>>& fields, const S& s,
                  std::ostream& os) {
  const S defaults;
  os << name << "\n";
  for (const auto& f : fields) {
    std::visit(
        [&](auto member) {
          const std::string unit = *f.unit ? std::string(" ") + f.unit : std::string();
          const bool is_default = s.*member == defaults.*member;
          os << fmt::format("  {:<26}{}{}{}\n", f.key, ValueText(s.*member), unit,
                            is_default ? "" : "   (default " + ValueText(defaults.*member) + ")");
        },
        f.member);
  }
}

// Range rules; messages name the file and the estimator.yaml key.
class EstimatorChecker {
 public:
  explicit EstimatorChecker(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& key, const std::string& message) const {
    throw Error(config_internal::OneLine(source_ + ": " + key + ": " + message));
  }
  void Positive(const std::string& key, double v) const {
    if (!(std::isfinite(v) && v > 0.0)) Fail(key, fmt::format("expected a number > 0, got {}", v));
  }
  void NonNegative(const std::string& key, double v) const {
    if (!(std::isfinite(v) && v >= 0.0)) {
      Fail(key, fmt::format("expected a number >= 0, got {}", v));
    }
  }
  void Finite(const std::string& key, double v) const {
    if (!std::isfinite(v)) Fail(key, fmt::format("expected a finite number, got {}", v));
  }
  void OpenUnit(const std::string& key, double v, bool include_one) const {
    if (!(v > 0.0 && (include_one ? v <= 1.0 : v < 1.0))) {
      Fail(key, fmt::format("expected a number in (0, 1{}, got {}", include_one ? "]" : ")", v));
    }
  }
  void AtLeast(const std::string& key, int v, int min) const {
    if (v < min) Fail(key, fmt::format("expected an integer >= {}, got {}", min, v));
  }

 private:
  std::string source_;
};

}  // namespace

EstimatorConfig ParseEstimatorConfig(const std::string& yaml_text, const std::string& source) {
  const YAML::Node root = config_internal::ParseYamlText(yaml_text, source);
  EstimatorConfig config;
  config.source = source;
  if (root.IsDefined() && !root.IsNull()) {  // an empty file means all defaults
    const YamlMap top(YamlValue(root, source, ""),
                      {"frontend", "coordinator", "backend", "sequential"});
    ReadSection(top, "frontend", FrontendFields(), &config.frontend);
    ReadSection(top, "coordinator", CoordinatorFields(), &config.coordinator);
    ReadSection(top, "backend", BackendFields(), &config.backend);
    top.Read("sequential", &config.sequential);
  }
  ValidateEstimatorConfig(config);
  return config;
}

EstimatorConfig LoadEstimatorConfig(const std::string& path) {
  return ParseEstimatorConfig(config_internal::ReadTextFile(path), path);
}

void ValidateEstimatorConfig(const EstimatorConfig& config) {
  const EstimatorChecker check(config.source.empty() ? "<defaults>" : config.source);
  const FrontendOptions& f = config.frontend;
  check.Positive("frontend.min_distance_px", f.min_distance_px);
  check.OpenUnit("frontend.quality_level", f.quality_level, true);
  check.AtLeast("frontend.klt_window_px", f.klt_window_px, 3);
  check.AtLeast("frontend.klt_pyramid_levels", f.klt_pyramid_levels, 0);
  check.AtLeast("frontend.klt_max_iterations", f.klt_max_iterations, 1);
  check.Positive("frontend.klt_epsilon", f.klt_epsilon);
  check.Finite("frontend.fb_check_px", f.fb_check_px);
  check.Positive("frontend.ransac_threshold_px", f.ransac_threshold_px);
  check.OpenUnit("frontend.ransac_confidence", f.ransac_confidence, false);
  check.AtLeast("frontend.border_px", f.border_px, 0);
  check.Positive("frontend.stereo_max_epipolar_px", f.stereo_max_epipolar_px);
  check.Positive("frontend.depth_edge_ratio", f.depth_edge_ratio);

  const CoordinatorOptions& c = config.coordinator;
  check.AtLeast("coordinator.total_features", c.total_features, 1);
  check.AtLeast("coordinator.min_features_per_camera", c.min_features_per_camera, 0);
  if (c.min_features_per_camera > c.total_features) {
    check.Fail("coordinator.min_features_per_camera",
               fmt::format("expected at most total_features ({}), got {}", c.total_features,
                           c.min_features_per_camera));
  }
  check.AtLeast("coordinator.exploration_features", c.exploration_features, 0);
  check.NonNegative("coordinator.priority_k", c.priority_k);
  check.NonNegative("coordinator.priority_dt_tolerance_s", c.priority_dt_tolerance_s);
  check.Positive("coordinator.max_starvation_s", c.max_starvation_s);
  check.NonNegative("coordinator.near_simultaneous_s", c.near_simultaneous_s);

  const BackendOptions& b = config.backend;
  check.AtLeast("backend.window_size", b.window_size, 4);
  check.Positive("backend.keyframe_parallax_deg", b.keyframe_parallax_deg);
  check.AtLeast("backend.keyframe_min_tracked", b.keyframe_min_tracked, 0);
  check.AtLeast("backend.min_observations", b.min_observations, 2);
  if (b.solver != "ceres" && b.solver != "structured") {
    check.Fail("backend.solver", "expected 'ceres' or 'structured', got '" + b.solver + "'");
  }
  check.AtLeast("backend.max_solver_iterations", b.max_solver_iterations, 1);
  check.Positive("backend.max_solver_time_s", b.max_solver_time_s);
  check.AtLeast("backend.num_threads", b.num_threads, 1);
  if (config.sequential && b.num_threads != 1) {
    check.Fail("backend.num_threads",
               fmt::format("expected 1 when sequential is true (deterministic mode), got {}",
                           b.num_threads));
  }
  check.Positive("backend.reprojection_huber_px", b.reprojection_huber_px);
  check.Positive("backend.outlier_reprojection_px", b.outlier_reprojection_px);
  check.Positive("backend.imu_noise_scale", b.imu_noise_scale);
  check.NonNegative("backend.calib_min_rotation_rate_deg_s", b.calib_min_rotation_rate_deg_s);
  check.AtLeast("backend.calib_min_long_tracks", b.calib_min_long_tracks, 0);
  check.AtLeast("backend.calib_min_track_length", b.calib_min_track_length, 2);
  check.NonNegative("backend.td_min_feature_speed_px_s", b.td_min_feature_speed_px_s);
  check.Positive("backend.td_max_offset_s", b.td_max_offset_s);
  check.Positive("backend.depth_gate_m", b.depth_gate_m);
  check.AtLeast("backend.init_min_frames", b.init_min_frames, 3);
  check.AtLeast("backend.init_min_inliers", b.init_min_inliers, 6);
  check.AtLeast("backend.init_min_features", b.init_min_features, 8);
  check.Positive("backend.init_accel_bias_sigma", b.init_accel_bias_sigma);
  check.Positive("backend.init_gyro_bias_sigma", b.init_gyro_bias_sigma);
  check.Positive("backend.init_max_gyro_bias", b.init_max_gyro_bias);
  check.Positive("backend.init_max_scale_change", b.init_max_scale_change);
  check.Positive("backend.init_max_gravity_change_deg", b.init_max_gravity_change_deg);
  check.NonNegative("backend.init_min_alignment_baseline_m", b.init_min_alignment_baseline_m);
  check.Positive("backend.rest_window_s", b.rest_window_s);
  check.Positive("backend.rest_filter_s", b.rest_filter_s);
  if (b.rest_filter_s > b.rest_window_s / 2) {
    check.Fail("backend.rest_filter_s",
               fmt::format("expected at most half of rest_window_s ({} s), got {}", b.rest_window_s,
                           b.rest_filter_s));
  }
  check.Positive("backend.rest_max_accel_deviation", b.rest_max_accel_deviation);
  check.Positive("backend.rest_max_gyro_deviation", b.rest_max_gyro_deviation);
  check.Positive("backend.rest_max_gravity_error", b.rest_max_gravity_error);
  check.NonNegative("backend.rest_max_disparity_px", b.rest_max_disparity_px);
  check.AtLeast("backend.rest_min_features", b.rest_min_features, 1);
  check.Positive("backend.zupt_velocity_sigma", b.zupt_velocity_sigma);
  check.Positive("backend.zupt_position_sigma", b.zupt_position_sigma);
  check.Positive("backend.zupt_rotation_sigma", b.zupt_rotation_sigma);
  check.Positive("backend.feature_sigma_px", b.feature_sigma_px);
  check.Positive("backend.min_depth_m", b.min_depth_m);
  check.Positive("backend.max_depth_m", b.max_depth_m);
  if (b.max_depth_m <= b.min_depth_m) {
    check.Fail("backend.max_depth_m", fmt::format("expected more than min_depth_m ({}), got {}",
                                                  b.min_depth_m, b.max_depth_m));
  }
  check.NonNegative("backend.min_triangulation_angle_deg", b.min_triangulation_angle_deg);
  check.Positive("backend.repropagate_accel_bias", b.repropagate_accel_bias);
  check.Positive("backend.repropagate_gyro_bias", b.repropagate_gyro_bias);
  check.Positive("backend.min_state_interval_s", b.min_state_interval_s);
  check.Positive("backend.max_imu_interval_s", b.max_imu_interval_s);
  check.NonNegative("backend.retime_threshold_s", b.retime_threshold_s);
  check.Positive("backend.imu_gap_restart_s", b.imu_gap_restart_s);
  check.NonNegative("backend.max_dead_reckoning_s", b.max_dead_reckoning_s);
  check.Positive("backend.failure_max_speed_m_s", b.failure_max_speed_m_s);
  check.Positive("backend.failure_max_accel_bias", b.failure_max_accel_bias);
  check.Positive("backend.failure_max_gyro_bias", b.failure_max_gyro_bias);
  check.Positive("backend.failure_max_jump_m", b.failure_max_jump_m);
  check.Positive("backend.failure_max_turn_deg", b.failure_max_turn_deg);
  check.NonNegative("backend.failure_max_turn_rate_rad_s", b.failure_max_turn_rate_rad_s);
  check.AtLeast("backend.failure_min_features", b.failure_min_features, 0);
  check.Positive("backend.failure_max_starved_s", b.failure_max_starved_s);
}

void ValidateAgainstRig(const EstimatorConfig& config, int num_modules) {
  const CoordinatorOptions& c = config.coordinator;
  const long long needed = static_cast<long long>(num_modules) * c.min_features_per_camera;
  if (needed > c.total_features) {
    const EstimatorChecker check(config.source.empty() ? "<defaults>" : config.source);
    check.Fail(
        "coordinator.min_features_per_camera",
        fmt::format("expected {} cameras * min_features_per_camera <= total_features ({}), "
                    "got {} * {} = {}",
                    num_modules, c.total_features, num_modules, c.min_features_per_camera, needed));
  }
}

std::string EstimatorConfigToYaml(const EstimatorConfig& config) {
  std::ostringstream os;
  os << "# vinsm estimator configuration (format: docs/CONFIG.md)\n";
  os << "sequential: " << ValueText(config.sequential) << "\n";
  WriteSection("frontend", FrontendFields(), config.frontend, os);
  WriteSection("coordinator", CoordinatorFields(), config.coordinator, os);
  WriteSection("backend", BackendFields(), config.backend, os);
  return os.str();
}

void PrintEstimatorConfig(const EstimatorConfig& config, std::ostream& os) {
  os << "estimator: " << (config.source.empty() ? "<defaults>" : config.source) << "\n";
  const EstimatorConfig defaults;
  os << fmt::format("{:<28}{}{}\n", "sequential", ValueText(config.sequential),
                    config.sequential == defaults.sequential
                        ? ""
                        : "   (default " + ValueText(defaults.sequential) + ")");
  PrintSection("frontend", FrontendFields(), config.frontend, os);
  PrintSection("coordinator", CoordinatorFields(), config.coordinator, os);
  PrintSection("backend", BackendFields(), config.backend, os);
}

}  // namespace vinsm
