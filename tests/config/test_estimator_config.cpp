#include <random>
#include <sstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "vinsm/config/estimator_config.h"
#include "vinsm/core/error.h"

namespace vinsm {
namespace {

void ExpectEqual(const EstimatorConfig& a, const EstimatorConfig& b) {
  const FrontendOptions& f = a.frontend;
  const FrontendOptions& g = b.frontend;
  EXPECT_EQ(f.clahe, g.clahe);
  EXPECT_EQ(f.min_distance_px, g.min_distance_px);
  EXPECT_EQ(f.quality_level, g.quality_level);
  EXPECT_EQ(f.klt_window_px, g.klt_window_px);
  EXPECT_EQ(f.klt_pyramid_levels, g.klt_pyramid_levels);
  EXPECT_EQ(f.klt_max_iterations, g.klt_max_iterations);
  EXPECT_EQ(f.klt_epsilon, g.klt_epsilon);
  EXPECT_EQ(f.fb_check_px, g.fb_check_px);
  EXPECT_EQ(f.ransac_threshold_px, g.ransac_threshold_px);
  EXPECT_EQ(f.ransac_confidence, g.ransac_confidence);
  EXPECT_EQ(f.border_px, g.border_px);
  EXPECT_EQ(f.stereo_max_epipolar_px, g.stereo_max_epipolar_px);
  EXPECT_EQ(f.depth_edge_ratio, g.depth_edge_ratio);
  const CoordinatorOptions& c = a.coordinator;
  const CoordinatorOptions& d = b.coordinator;
  EXPECT_EQ(c.total_features, d.total_features);
  EXPECT_EQ(c.min_features_per_camera, d.min_features_per_camera);
  EXPECT_EQ(c.exploration_features, d.exploration_features);
  EXPECT_EQ(c.priority_k, d.priority_k);
  EXPECT_EQ(c.priority_dt_tolerance_s, d.priority_dt_tolerance_s);
  EXPECT_EQ(c.max_starvation_s, d.max_starvation_s);
  EXPECT_EQ(c.allocation_enabled, d.allocation_enabled);
  EXPECT_EQ(c.priority_enabled, d.priority_enabled);
  EXPECT_EQ(c.near_simultaneous_s, d.near_simultaneous_s);
  const BackendOptions& x = a.backend;
  const BackendOptions& y = b.backend;
  EXPECT_EQ(x.window_size, y.window_size);
  EXPECT_EQ(x.keyframe_parallax_deg, y.keyframe_parallax_deg);
  EXPECT_EQ(x.keyframe_min_tracked, y.keyframe_min_tracked);
  EXPECT_EQ(x.min_observations, y.min_observations);
  EXPECT_EQ(x.solver, y.solver);
  EXPECT_EQ(x.max_solver_iterations, y.max_solver_iterations);
  EXPECT_EQ(x.max_solver_time_s, y.max_solver_time_s);
  EXPECT_EQ(x.num_threads, y.num_threads);
  EXPECT_EQ(x.reprojection_huber_px, y.reprojection_huber_px);
  EXPECT_EQ(x.outlier_reprojection_px, y.outlier_reprojection_px);
  EXPECT_EQ(x.imu_noise_scale, y.imu_noise_scale);
  EXPECT_EQ(x.estimate_extrinsic, y.estimate_extrinsic);
  EXPECT_EQ(x.estimate_td, y.estimate_td);
  EXPECT_EQ(x.depth_gate_m, y.depth_gate_m);
  EXPECT_EQ(x.init_max_gyro_bias, y.init_max_gyro_bias);
  EXPECT_EQ(x.init_max_scale_change, y.init_max_scale_change);
  EXPECT_EQ(x.init_max_gravity_change_deg, y.init_max_gravity_change_deg);
  EXPECT_EQ(x.init_min_alignment_baseline_m, y.init_min_alignment_baseline_m);
  EXPECT_EQ(x.init_min_features, y.init_min_features);
  EXPECT_EQ(x.rest_window_s, y.rest_window_s);
  EXPECT_EQ(x.rest_filter_s, y.rest_filter_s);
  EXPECT_EQ(x.rest_max_accel_deviation, y.rest_max_accel_deviation);
  EXPECT_EQ(x.rest_max_gyro_deviation, y.rest_max_gyro_deviation);
  EXPECT_EQ(x.rest_max_gravity_error, y.rest_max_gravity_error);
  EXPECT_EQ(x.rest_max_disparity_px, y.rest_max_disparity_px);
  EXPECT_EQ(x.rest_min_features, y.rest_min_features);
  EXPECT_EQ(x.static_init, y.static_init);
  EXPECT_EQ(x.zupt, y.zupt);
  EXPECT_EQ(x.zupt_velocity_sigma, y.zupt_velocity_sigma);
  EXPECT_EQ(x.zupt_position_sigma, y.zupt_position_sigma);
  EXPECT_EQ(x.zupt_rotation_sigma, y.zupt_rotation_sigma);
  EXPECT_EQ(x.feature_sigma_px, y.feature_sigma_px);
  EXPECT_EQ(x.min_depth_m, y.min_depth_m);
  EXPECT_EQ(x.max_depth_m, y.max_depth_m);
  EXPECT_EQ(x.min_triangulation_angle_deg, y.min_triangulation_angle_deg);
  EXPECT_EQ(x.repropagate_accel_bias, y.repropagate_accel_bias);
  EXPECT_EQ(x.repropagate_gyro_bias, y.repropagate_gyro_bias);
  EXPECT_EQ(x.min_state_interval_s, y.min_state_interval_s);
  EXPECT_EQ(x.max_imu_interval_s, y.max_imu_interval_s);
  EXPECT_EQ(x.retime_threshold_s, y.retime_threshold_s);
  EXPECT_EQ(x.imu_gap_restart_s, y.imu_gap_restart_s);
  EXPECT_EQ(x.max_dead_reckoning_s, y.max_dead_reckoning_s);
  EXPECT_EQ(x.failure_max_speed_m_s, y.failure_max_speed_m_s);
  EXPECT_EQ(x.failure_max_accel_bias, y.failure_max_accel_bias);
  EXPECT_EQ(x.failure_max_gyro_bias, y.failure_max_gyro_bias);
  EXPECT_EQ(x.failure_max_jump_m, y.failure_max_jump_m);
  EXPECT_EQ(x.failure_max_turn_deg, y.failure_max_turn_deg);
  EXPECT_EQ(x.failure_max_turn_rate_rad_s, y.failure_max_turn_rate_rad_s);
  EXPECT_EQ(x.failure_min_features, y.failure_min_features);
  EXPECT_EQ(x.failure_max_starved_s, y.failure_max_starved_s);
  EXPECT_EQ(a.sequential, b.sequential);
}

// Every field moved away from its default to a valid, non-round value.
EstimatorConfig RandomConfig(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.1, 0.9);
  std::uniform_int_distribution<int> coin(0, 1);
  EstimatorConfig c;
  c.frontend.clahe = !c.frontend.clahe;
  c.frontend.min_distance_px = 20.0 + 20.0 * u(rng);
  c.frontend.quality_level = 0.05 * u(rng);
  c.frontend.klt_window_px = 15 + 2 * coin(rng);
  c.frontend.klt_pyramid_levels = 2 + coin(rng) * 2;
  c.frontend.klt_max_iterations = 20 + coin(rng);
  c.frontend.klt_epsilon = 0.03 * u(rng);
  c.frontend.fb_check_px = -u(rng);  // disabled
  c.frontend.ransac_threshold_px = 2.0 * u(rng);
  c.frontend.ransac_confidence = 0.9 + 0.1 * u(rng);
  c.frontend.border_px = 3 + coin(rng);
  c.frontend.stereo_max_epipolar_px = 3.0 * u(rng);
  c.frontend.depth_edge_ratio = 0.1 * u(rng);
  c.coordinator.total_features = 400 + coin(rng);
  c.coordinator.min_features_per_camera = 20 + coin(rng);
  c.coordinator.exploration_features = 10 + coin(rng);
  c.coordinator.priority_k = 40.0 * u(rng);
  c.coordinator.priority_dt_tolerance_s = 0.02 * u(rng);
  c.coordinator.max_starvation_s = 2.0 * u(rng);
  c.coordinator.allocation_enabled = false;
  c.coordinator.priority_enabled = false;
  c.coordinator.near_simultaneous_s = 0.01 * u(rng);
  c.backend.window_size = 15 + coin(rng);
  c.backend.keyframe_parallax_deg = 2.0 * u(rng);
  c.backend.keyframe_min_tracked = 30 + coin(rng);
  c.backend.min_observations = 3 + coin(rng);
  c.backend.solver = "structured";
  c.backend.max_solver_iterations = 12 + coin(rng);
  c.backend.max_solver_time_s = 0.1 * u(rng);
  c.backend.num_threads = 3;
  c.backend.reprojection_huber_px = 2.0 * u(rng);
  c.backend.outlier_reprojection_px = 5.0 * u(rng);
  c.backend.imu_noise_scale = 3.0 * u(rng);
  c.backend.estimate_extrinsic = true;
  c.backend.estimate_td = true;
  c.backend.depth_gate_m = u(rng);
  c.backend.init_max_gyro_bias *= 1.0 + u(rng);
  c.backend.init_max_scale_change *= 1.0 + u(rng);
  c.backend.init_max_gravity_change_deg *= 1.0 + u(rng);
  c.backend.init_min_alignment_baseline_m *= 1.0 + u(rng);
  c.backend.init_min_features = 20 + coin(rng);
  c.backend.rest_window_s *= 1.0 + u(rng);
  c.backend.rest_filter_s *= 1.0 + u(rng);
  c.backend.rest_max_accel_deviation *= 1.0 + u(rng);
  c.backend.rest_max_gyro_deviation *= 1.0 + u(rng);
  c.backend.rest_max_gravity_error *= 1.0 + u(rng);
  c.backend.rest_max_disparity_px *= 1.0 + u(rng);
  c.backend.rest_min_features = 12 + coin(rng);
  c.backend.static_init = false;
  c.backend.zupt = false;
  c.backend.zupt_velocity_sigma *= 1.0 + u(rng);
  c.backend.zupt_position_sigma *= 1.0 + u(rng);
  c.backend.zupt_rotation_sigma *= 1.0 + u(rng);
  c.backend.feature_sigma_px *= 1.0 + u(rng);
  c.backend.min_depth_m *= 1.0 + u(rng);
  c.backend.max_depth_m = 40.0 + 10.0 * u(rng);
  c.backend.min_triangulation_angle_deg *= 1.0 + u(rng);
  c.backend.repropagate_accel_bias *= 1.0 + u(rng);
  c.backend.repropagate_gyro_bias *= 1.0 + u(rng);
  c.backend.min_state_interval_s *= 1.0 + u(rng);
  c.backend.max_imu_interval_s *= 1.0 + u(rng);
  c.backend.retime_threshold_s *= 1.0 + u(rng);
  c.backend.imu_gap_restart_s *= 1.0 + u(rng);
  c.backend.max_dead_reckoning_s *= 1.0 + u(rng);
  c.backend.failure_max_speed_m_s *= 1.0 + u(rng);
  c.backend.failure_max_accel_bias *= 1.0 + u(rng);
  c.backend.failure_max_gyro_bias *= 1.0 + u(rng);
  c.backend.failure_max_jump_m *= 1.0 + u(rng);
  c.backend.failure_max_turn_deg *= 1.0 + u(rng);
  c.backend.failure_max_turn_rate_rad_s *= 1.0 + u(rng);
  c.backend.failure_min_features = 7 + coin(rng);
  c.backend.failure_max_starved_s *= 1.0 + u(rng);
  c.sequential = false;
  c.source = "random.yaml";
  return c;
}

TEST(EstimatorConfig, EmptyTextGivesDefaults) {
  const EstimatorConfig defaults;
  for (const char* text : {"", "# only a comment\n", "frontend:\nbackend:\n"}) {
    const EstimatorConfig c = ParseEstimatorConfig(text, "empty.yaml");
    ExpectEqual(c, defaults);
    EXPECT_EQ(c.source, "empty.yaml");
  }
  ValidateEstimatorConfig(defaults);
}

TEST(EstimatorConfig, RoundTrip) {
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const EstimatorConfig c = RandomConfig(seed);
    ValidateEstimatorConfig(c);
    const EstimatorConfig back = ParseEstimatorConfig(EstimatorConfigToYaml(c), "back.yaml");
    ExpectEqual(c, back);
  }
}

TEST(EstimatorConfig, PartialFileKeepsOtherDefaults) {
  const EstimatorConfig c = ParseEstimatorConfig(
      "backend:\n  window_size: 11\ncoordinator:\n  priority_k: 0\n", "p.yaml");
  const EstimatorConfig defaults;
  EXPECT_EQ(c.backend.window_size, 11);
  EXPECT_EQ(c.coordinator.priority_k, 0.0);
  EXPECT_EQ(c.backend.keyframe_parallax_deg, defaults.backend.keyframe_parallax_deg);
  EXPECT_EQ(c.frontend.klt_window_px, defaults.frontend.klt_window_px);
}

TEST(EstimatorConfig, ExampleFileLoads) {
  const EstimatorConfig c =
      LoadEstimatorConfig(std::string(VINSM_SOURCE_DIR) + "/config/euroc/estimator.yaml");
  // The example must spell out every key: its text round-trips to the same values.
  ExpectEqual(c, ParseEstimatorConfig(EstimatorConfigToYaml(c), "x.yaml"));
  EXPECT_TRUE(c.sequential);
  ValidateAgainstRig(c, 1);
}

TEST(EstimatorConfig, ValidateAgainstRigChecksFeatureFloor) {
  EstimatorConfig c;
  c.source = "est.yaml";
  c.coordinator.total_features = 100;
  c.coordinator.min_features_per_camera = 30;
  ValidateAgainstRig(c, 3);  // 90 <= 100
  try {
    ValidateAgainstRig(c, 4);  // 120 > 100
    FAIL() << "4 * 30 > 100 accepted";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("est.yaml: coordinator.min_features_per_camera"), std::string::npos) << msg;
    EXPECT_NE(msg.find("4 * 30 = 120"), std::string::npos) << msg;
  }
}

TEST(EstimatorConfig, PrintShowsEveryValueAndMarksChanges) {
  const EstimatorConfig c = RandomConfig(5);
  std::ostringstream os;
  PrintEstimatorConfig(c, os);
  const std::string out = os.str();
  for (const double v :
       {c.frontend.min_distance_px, c.frontend.quality_level, c.frontend.klt_epsilon,
        c.frontend.fb_check_px, c.frontend.ransac_threshold_px, c.frontend.ransac_confidence,
        c.frontend.stereo_max_epipolar_px, c.frontend.depth_edge_ratio, c.coordinator.priority_k,
        c.coordinator.priority_dt_tolerance_s, c.coordinator.max_starvation_s,
        c.coordinator.near_simultaneous_s, c.backend.keyframe_parallax_deg,
        c.backend.max_solver_time_s, c.backend.reprojection_huber_px,
        c.backend.outlier_reprojection_px, c.backend.imu_noise_scale, c.backend.depth_gate_m}) {
    EXPECT_NE(out.find(fmt::format("{}", v)), std::string::npos) << v << "\n" << out;
  }
  for (const char* key : {"clahe", "klt_window_px", "total_features", "exploration_features",
                          "window_size", "estimate_td", "sequential"}) {
    EXPECT_NE(out.find(key), std::string::npos) << key;
  }
  // Every value differs from its default, so every line names its default.
  const EstimatorConfig defaults;
  EXPECT_NE(out.find(fmt::format("{:<26}{} frames   (default {})", "window_size",
                                 c.backend.window_size, defaults.backend.window_size)),
            std::string::npos)
      << out;
}

}  // namespace
}  // namespace vinsm
