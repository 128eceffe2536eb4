// Table-driven rejection tests: each broken rig.yaml / estimator.yaml text must be rejected with
// one vinsm::Error naming the file, the key path and the expectation.

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"

namespace vinsm {
namespace {

// A valid rig: modules[0] stereo "front", modules[1] rgbd "down", modules[2] mono "up".
constexpr const char* kGoodRig = R"(imu:
  rate_hz: 200
  gyro_noise_density: 1.6968e-04
  gyro_random_walk: 1.9393e-05
  accel_noise_density: 2.0e-3
  accel_random_walk: 3.0e-3
  gravity_magnitude: 9.81
modules:
  - id: front
    type: stereo
    rate_hz: 20
    t_d: 0.001
    folder: cam0
    folder_right: cam1
    cam0:
      model: pinhole-radtan
      width: 752
      height: 480
      intrinsics: [458.654, 457.296, 367.215, 248.375]
      distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
    T_imu_cam:
      - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]
      - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]
      - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]
      - [0.0, 0.0, 0.0, 1.0]
    cam1:
      model: pinhole-radtan
      width: 752
      height: 480
      intrinsics: [457.587, 456.134, 379.999, 255.238]
      distortion: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]
    T_imu_cam1:
      - [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556]
      - [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024]
      - [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038]
      - [0.0, 0.0, 0.0, 1.0]
  - id: down
    type: rgbd
    rate_hz: 15
    folder: rgb0
    depth_folder: depth0
    cam0:
      model: pinhole-radtan
      width: 640
      height: 480
      intrinsics: [525.0, 525.0, 319.5, 239.5]
    T_imu_cam: [0, -1, 0, 0.03, -1, 0, 0, 0, 0, 0, -1, -0.08, 0, 0, 0, 1]
    depth:
      scale: 0.001
      min_m: 0.2
      max_m: 6.0
      noise_sigma_m: 0.01
  - id: up
    type: mono
    rate_hz: 30
    folder: cam2
    cam0:
      model: equidistant
      width: 640
      height: 400
      intrinsics: [285.0, 285.5, 320.5, 200.5]
      distortion: [-0.01, 0.04, -0.04, 0.01]
    T_imu_cam:
      - [0, 1, 0, 0]
      - [-1, 0, 0, 0.025]
      - [0, 0, 1, 0.06]
      - [0, 0, 0, 1]
)";

struct BrokenCase {
  const char* name;
  const char* find;                 // first occurrence in the good text ...
  const char* replace;              // ... replaced by this
  std::vector<const char*> expect;  // substrings of the error message (besides the file name)
};

std::string Apply(const std::string& good, const BrokenCase& c) {
  std::string text = good;
  const std::size_t pos = text.find(c.find);
  if (pos == std::string::npos) {
    ADD_FAILURE() << c.name << ": '" << c.find << "' not in the good text";
    return text;
  }
  text.replace(pos, std::string(c.find).size(), c.replace);
  EXPECT_NE(text, good) << c.name;
  return text;
}

template <class ParseFn>
void ExpectRejected(const BrokenCase& c, const std::string& text, const std::string& file,
                    ParseFn parse) {
  SCOPED_TRACE(c.name);
  try {
    parse(text, file);
    ADD_FAILURE() << c.name << ": accepted\n" << text;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(file, 0), 0u) << "message does not start with the file: " << msg;
    for (const char* s : c.expect) {
      EXPECT_NE(msg.find(s), std::string::npos) << "'" << s << "' not in: " << msg;
    }
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
  }
}

TEST(ConfigErrors, GoodTextsAreAccepted) {
  const RigConfig rig = ParseRigConfig(kGoodRig, "rig.yaml");
  EXPECT_EQ(rig.modules.size(), 3u);
  ParseEstimatorConfig("backend:\n  window_size: 10\n", "estimator.yaml");
}

TEST(ConfigErrors, BrokenRigsAreRejectedWithFileKeyAndExpectation) {
  const std::vector<BrokenCase> cases = {
      {"syntax error",
       "intrinsics: [458.654, 457.296, 367.215, 248.375]",
       "intrinsics: [458.654, 457.296, 367.215, 248.375]]",
       {"rig.yaml:19:", "YAML syntax error: illegal flow end"}},
      {"unclosed list",
       "[525.0, 525.0, 319.5, 239.5]",
       "[525.0, 525.0, 319.5, 239.5",
       {"YAML syntax error"}},
      {"unknown top-level key",
       "modules:\n",
       "modules:\nmodule:\n",
       {"rig.yaml:9:1: module: unknown key 'module'", "valid keys: imu, modules"}},
      {"unknown imu key",
       "  gravity_magnitude: 9.81",
       "  gravity: 9.81",
       {"imu.gravity: unknown key 'gravity'", "valid keys: rate_hz, gyro_noise_density"}},
      {"unknown module key",
       "    t_d: 0.001",
       "    td: 0.001",
       {"modules[0].td: unknown key 'td'", "t_d", "T_imu_cam1"}},
      {"unknown camera key",
       "      width: 640\n      height: 480",
       "      widht: 640\n      height: 480",
       {"modules[1].cam0.widht: unknown key", "valid keys: model, width, height"}},
      {"unknown depth key",
       "      scale: 0.001",
       "      scal: 0.001",
       {"modules[1].depth.scal: unknown key", "noise_sigma_m"}},
      {"duplicate key",
       "  rate_hz: 200\n",
       "  rate_hz: 200\n  rate_hz: 400\n",
       {"imu.rate_hz: duplicate key 'rate_hz'"}},
      {"misspelled imu section", "imu:\n", "imux:\n", {"rig.yaml:1:1: imux: unknown key 'imux'"}},
      {"missing imu rate", "  rate_hz: 200\n", "", {"imu: missing required key 'rate_hz'"}},
      {"misspelled modules",
       "modules:\n  - id: front",
       "module:\n  - id: front",
       {"module: unknown key 'module'", "valid keys: imu, modules"}},
      {"imu rate not a number",
       "rate_hz: 200",
       "rate_hz: fast",
       {"imu.rate_hz: expected a number, got a string 'fast'"}},
      {"imu rate negative",
       "rate_hz: 200",
       "rate_hz: -200",
       {"imu.rate_hz: expected a number > 0 (Hz), got -200"}},
      {"zero gyro density",
       "gyro_noise_density: 1.6968e-04",
       "gyro_noise_density: 0",
       {"imu.gyro_noise_density: expected a number > 0"}},
      {"negative accel walk",
       "accel_random_walk: 3.0e-3",
       "accel_random_walk: -3.0e-3",
       {"imu.accel_random_walk: expected a number >= 0"}},
      {"nan gravity",
       "gravity_magnitude: 9.81",
       "gravity_magnitude: .nan",
       {"imu.gravity_magnitude: expected a finite number"}},
      {"type unknown",
       "type: stereo",
       "type: trinocular",
       {"modules[0].type: expected one of mono, stereo, rgbd, got a string 'trinocular'"}},
      {"missing id", "  - id: up\n", "  - folder_x: up\n", {"modules[2].folder_x: unknown key"}},
      {"missing type", "    type: mono\n", "", {"modules[2]: missing required key 'type'"}},
      {"duplicate id",
       "id: up",
       "id: front",
       {"modules[2].id: expected a unique module id, got 'front' (also modules[0])"}},
      {"T is a string",
       "T_imu_cam: [0, -1, 0, 0.03, -1, 0, 0, 0, 0, 0, -1, -0.08, 0, 0, 0, 1]",
       "T_imu_cam: identity",
       {"modules[1].T_imu_cam: expected a 4x4 matrix (list of 4 lists of 4 numbers or 16 "
        "numbers), got a string 'identity'"}},
      {"T has 15 numbers",
       "-0.08, 0, 0, 0, 1]",
       "-0.08, 0, 0, 1]",
       {"modules[1].T_imu_cam: expected a 4x4 matrix", "got a list of 15 items"}},
      {"T row too short",
       "      - [-1, 0, 0, 0.025]",
       "      - [-1, 0, 0]",
       {"modules[2].T_imu_cam[1]: expected a row of 4 numbers", "got a list of 3 items"}},
      {"T entry not a number",
       "      - [0, 0, 1, 0.06]",
       "      - [0, 0, one, 0.06]",
       {"modules[2].T_imu_cam[2][2]: expected a finite number"}},
      {"T not orthonormal",
       "      - [0, 0, 1, 0.06]",
       "      - [0, 0, 1.1, 0.06]",
       {"modules[2].T_imu_cam: expected a 4x4 rigid transform (rotation part not orthonormal"}},
      {"T reflection",
       "      - [0, 0, 1, 0.06]",
       "      - [0, 0, -1, 0.06]",
       {"modules[2].T_imu_cam: expected a 4x4 rigid transform", "det R = -1"}},
      {"T last row",
       "      - [0, 0, 0, 1]\n",
       "      - [0, 0, 1, 1]\n",
       {"modules[2].T_imu_cam: expected a 4x4 rigid transform (last row must be 0 0 0 1)"}},
      {"misspelled cam1",
       "    cam1:\n      model: pinhole-radtan\n      width: 752",
       "    camX:\n      model: pinhole-radtan\n      width: 752",
       {"modules[0].camX: unknown key"}},
      {"stereo without cam1",
       "    cam1:\n      model: pinhole-radtan\n      width: 752\n      height: 480\n"
       "      intrinsics: [457.587, 456.134, 379.999, 255.238]\n"
       "      distortion: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]\n",
       "",
       {"modules[0]: missing required key 'cam1' (stereo modules need the right camera)"}},
      {"stereo without T_imu_cam1",
       "    T_imu_cam1:\n"
       "      - [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556]\n"
       "      - [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024]\n"
       "      - [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038]\n"
       "      - [0.0, 0.0, 0.0, 1.0]\n",
       "",
       {"modules[0]: missing required key 'T_imu_cam1'"}},
      {"stereo without folder_right",
       "    folder_right: cam1\n",
       "",
       {"modules[0]: missing required key 'folder_right'"}},
      {"mono with cam1",
       "    folder: cam2\n",
       "    folder: cam2\n    cam1: {model: equidistant, width: 640, height: 400, "
       "intrinsics: [285, 285, 320, 200]}\n",
       {"modules[2].cam1: not allowed for a mono module (only stereo)"}},
      {"mono with folder_right",
       "    folder: cam2\n",
       "    folder: cam2\n    folder_right: cam3\n",
       {"modules[2].folder_right: not allowed for a mono module"}},
      {"mono with depth",
       "    folder: cam2\n",
       "    folder: cam2\n    depth: {scale: 0.001}\n",
       {"modules[2].depth: not allowed for a mono module"}},
      {"mono with depth folder",
       "    folder: cam2\n",
       "    folder: cam2\n    depth_folder: d\n",
       {"modules[2].depth_folder: not allowed for a mono module (only rgbd)"}},
      {"rgbd without depth folder",
       "    depth_folder: depth0\n",
       "",
       {"modules[1]: missing required key 'depth_folder'"}},
      {"depth min >= max",
       "min_m: 0.2",
       "min_m: 7.0",
       {"modules[1].depth.min_m: expected min_m < max_m, got min_m 7 max_m 6"}},
      {"depth zero noise",
       "noise_sigma_m: 0.01",
       "noise_sigma_m: 0",
       {"modules[1].depth.noise_sigma_m: expected a number > 0"}},
      {"intrinsics 3 numbers",
       "intrinsics: [525.0, 525.0, 319.5, 239.5]",
       "intrinsics: [525.0, 525.0, 319.5]",
       {"modules[1].cam0.intrinsics: expected a list of 4 numbers [fx, fy, cx, cy], got a list of "
        "3 items"}},
      {"intrinsics element string",
       "[285.0, 285.5, 320.5, 200.5]",
       "[285.0, f, 320.5, 200.5]",
       {"modules[2].cam0.intrinsics[1]: expected a finite number"}},
      {"negative fx",
       "[285.0, 285.5, 320.5, 200.5]",
       "[-285.0, 285.5, 320.5, 200.5]",
       {"modules[2].cam0.intrinsics: expected fx > 0 and fy > 0"}},
      {"principal point outside",
       "[285.0, 285.5, 320.5, 200.5]",
       "[320.5, 200.5, 285.0, 1285.5]",
       {"modules[2].cam0.intrinsics: expected the principal point inside the 640x400 image"}},
      {"zero width",
       "      width: 640\n      height: 400",
       "      width: 0\n      height: 400",
       {"modules[2].cam0.width: expected an integer > 0"}},
      {"fractional width",
       "      width: 640\n      height: 400",
       "      width: 640.5\n      height: 400",
       {"modules[2].cam0.width: expected an integer, got the number 640.5"}},
      {"distortion not a list",
       "distortion: [-0.01, 0.04, -0.04, 0.01]",
       "distortion: none",
       {"modules[2].cam0.distortion: expected a list of numbers, got a string 'none'"}},
      {"unknown camera model",
       "model: equidistant",
       "model: omni",
       {"modules[2].cam0", "unknown camera model 'omni'"}},
      {"wrong distortion count",
       "distortion: [-0.01, 0.04, -0.04, 0.01]",
       "distortion: [-0.01, 0.04]",
       {"modules[2].cam0", "distortion: expected 0 or 4"}},
      {"misspelled cam0",
       "    cam0:\n      model: equidistant",
       "    camZ:\n      model: equidistant",
       {"modules[2].camZ: unknown key"}},
      {"duplicate cam0",
       "    folder: rgb0\n",
       "    folder: rgb0\n    cam0: 3\n",
       {"modules[1].cam0: duplicate key 'cam0'"}},
      {"cam0 is a number",
       "    cam0:\n      model: pinhole-radtan\n      width: 640\n      height: 480\n"
       "      intrinsics: [525.0, 525.0, 319.5, 239.5]\n",
       "    cam0: 3\n",
       {"modules[1].cam0: expected a map of keys, got the number 3"}},
      {"missing cam0",
       "    cam0:\n      model: pinhole-radtan\n      width: 640\n      height: 480\n"
       "      intrinsics: [525.0, 525.0, 319.5, 239.5]\n",
       "",
       {"modules[1]: missing required key 'cam0'"}},
      {"missing T_imu_cam",
       "    T_imu_cam: [0, -1, 0, 0.03, -1, 0, 0, 0, 0, 0, -1, -0.08, 0, 0, 0, 1]\n",
       "",
       {"modules[1]: missing required key 'T_imu_cam'"}},
      {"t_d too large",
       "t_d: 0.001",
       "t_d: 5",
       {"modules[0].t_d: expected a time offset in seconds with |t_d| <= 1, got 5"}},
      {"module rate zero",
       "rate_hz: 15",
       "rate_hz: 0",
       {"modules[1].rate_hz: expected a number > 0 (Hz), got 0"}},
      {"shared folder",
       "folder: cam2",
       "folder: cam1",
       {"modules[2].folder: expected a folder used by no other sensor, got 'cam1' twice"}},
      {"zero baseline",
       "      - [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556]\n"
       "      - [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024]\n"
       "      - [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038]\n",
       "      - [0.0125552670891, -0.999755099723, 0.0182237714554, -0.0216401454975]\n"
       "      - [0.999598781151, 0.0130119051815, 0.0251588363115, -0.064676986768]\n"
       "      - [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00981073058949]\n",
       {"modules[0].T_imu_cam1: expected a stereo baseline >= 0.1 mm"}},
      {"empty id", "id: up", "id: ''", {"modules[2].id: expected a non-empty module id"}},
  };
  ASSERT_GE(cases.size(), 30u);
  for (const BrokenCase& c : cases) {
    ExpectRejected(c, Apply(kGoodRig, c), "rig.yaml", ParseRigConfig);
  }
}

TEST(ConfigErrors, StructurallyBrokenRigs) {
  const std::vector<std::pair<std::string, std::vector<const char*>>> cases = {
      {"", {"rig.yaml: empty file: expected a rig with keys imu and modules"}},
      {"modules: []\n", {"rig.yaml:1:1: missing required key 'imu'"}},
      {"- 1\n- 2\n", {"rig.yaml:1:1: expected a map of keys, got a list of 2 items"}},
      {"imu: [200]\nmodules: []\n", {"rig.yaml:1:6: imu: expected a map of keys, got a list"}},
      {std::string("imu:\n  rate_hz: 200\n  gyro_noise_density: 1e-4\n  gyro_random_walk: 0\n"
                   "  accel_noise_density: 1e-3\n  accel_random_walk: 0\nmodules: []\n"),
       {"rig.yaml: modules: expected at least one camera module"}},
      {std::string("imu:\n  rate_hz: 200\n  gyro_noise_density: 1e-4\n  gyro_random_walk: 0\n"
                   "  accel_noise_density: 1e-3\n  accel_random_walk: 0\nmodules: 5\n"),
       {"rig.yaml:7:10: modules: expected a list of camera modules, got the number 5"}},
      {std::string("imu:\n  rate_hz: 200\n  gyro_noise_density: 1e-4\n  gyro_random_walk: 0\n"
                   "  accel_noise_density: 1e-3\n  accel_random_walk: 0\n"),
       {"rig.yaml:1:1: missing required key 'modules'"}},
  };
  for (const auto& [text, expect] : cases) {
    const BrokenCase c{"structural", "", "", expect};
    ExpectRejected(c, text, "rig.yaml", ParseRigConfig);
  }
}

TEST(ConfigErrors, BrokenEstimatorsAreRejectedWithFileKeyAndExpectation) {
  const std::vector<std::pair<std::string, std::vector<const char*>>> cases = {
      {"frontent:\n  clahe: true\n",
       {"estimator.yaml:1:1: frontent: unknown key 'frontent'",
        "valid keys: frontend, coordinator, backend, sequential"}},
      {"backend:\n  windowsize: 3\n",
       {"estimator.yaml:2:3: backend.windowsize: unknown key 'windowsize'", "window_size"}},
      {"backend:\n  window_size: 3\n",
       {"estimator.yaml: backend.window_size: expected an integer >= 4, got 3"}},
      {"backend:\n  window_size: 10.5\n",
       {"estimator.yaml:2:16: backend.window_size: expected an integer, got the number 10.5"}},
      {"backend: 5\n", {"estimator.yaml:1:10: backend: expected a map of keys, got the number 5"}},
      {"backend:\n  min_observations: 1\n",
       {"backend.min_observations: expected an integer >= 2, got 1"}},
      {"backend:\n  num_threads: 4\n",
       {"backend.num_threads: expected 1 when sequential is true (deterministic mode), got 4"}},
      {"backend:\n  num_threads: 0\nsequential: false\n",
       {"backend.num_threads: expected an integer >= 1, got 0"}},
      {"backend:\n  solver: gtsam\n",
       {"backend.solver: expected 'ceres' or 'structured', got 'gtsam'"}},
      {"backend:\n  max_solver_time_s: 0\n",
       {"backend.max_solver_time_s: expected a number > 0, got 0"}},
      {"backend:\n  reprojection_huber_px: -1\n",
       {"backend.reprojection_huber_px: expected a number > 0"}},
      {"backend:\n  estimate_td: maybe\n",
       {"backend.estimate_td: expected true or false, got a string 'maybe'"}},
      {"backend:\n  imu_gap_restart_s: 0\n",
       {"estimator.yaml: backend.imu_gap_restart_s: expected a number > 0, got 0"}},
      {"backend:\n  max_depth_m: 0.05\n",
       {"estimator.yaml: backend.max_depth_m: expected more than min_depth_m (0.1), got 0.05"}},
      {"backend:\n  failure_min_features: -1\n",
       {"backend.failure_min_features: expected an integer >= 0, got -1"}},
      {"backend:\n  retime_threshold_s: -0.001\n",
       {"backend.retime_threshold_s: expected a number >= 0"}},
      {"coordinator:\n  total_features: 0\n",
       {"coordinator.total_features: expected an integer >= 1, got 0"}},
      {"coordinator:\n  priority_k: -1\n",
       {"coordinator.priority_k: expected a number >= 0, got -1"}},
      {"coordinator:\n  total_features: 20\n",
       {"coordinator.min_features_per_camera: expected at most total_features (20), got 30"}},
      {"coordinator:\n  exploration_features: -1\n",
       {"coordinator.exploration_features: expected an integer >= 0, got -1"}},
      {"coordinator:\n  max_starvation_s: 0\n",
       {"coordinator.max_starvation_s: expected a number > 0, got 0"}},
      {"coordinator:\n  priority_dt_tolerance_s: -0.01\n",
       {"coordinator.priority_dt_tolerance_s: expected a number >= 0"}},
      {"coordinator:\n  near_simultaneous_s: -0.1\n",
       {"coordinator.near_simultaneous_s: expected a number >= 0"}},
      {"coordinator:\n  allocation_enabled: 2\n",
       {"coordinator.allocation_enabled: expected true or false, got the number 2"}},
      {"frontend:\n  min_distance_px: 0\n", {"frontend.min_distance_px: expected a number > 0"}},
      {"frontend:\n  quality_level: 1.5\n",
       {"frontend.quality_level: expected a number in (0, 1], got 1.5"}},
      {"frontend:\n  ransac_confidence: 1\n",
       {"frontend.ransac_confidence: expected a number in (0, 1), got 1"}},
      {"frontend:\n  klt_window_px: 1\n",
       {"frontend.klt_window_px: expected an integer >= 3, got 1"}},
      {"frontend:\n  klt_pyramid_levels: -1\n",
       {"frontend.klt_pyramid_levels: expected an integer >= 0"}},
      {"frontend:\n  fb_check_px: .inf\n", {"frontend.fb_check_px: expected a finite number"}},
      {"frontend:\n  clahe: [true]\n",
       {"frontend.clahe: expected true or false, got a list of 1 items"}},
      {"sequential: 3\n",
       {"estimator.yaml:1:13: sequential: expected true or false, got the number 3"}},
      {"frontend:\n  clahe: true\n  clahe: false\n", {"frontend.clahe: duplicate key 'clahe'"}},
      {"frontend: {clahe: true\n", {"estimator.yaml:", "YAML syntax error"}},
      {"- backend\n", {"estimator.yaml:1:1: expected a map of keys, got a list of 1 items"}},
  };
  for (const auto& [text, expect] : cases) {
    const BrokenCase c{text.c_str(), "", "", expect};
    ExpectRejected(c, text, "estimator.yaml", ParseEstimatorConfig);
  }
}

// ---- broken files -------------------------------------------------------------------------------
// The same rule through the loaders that read files (LoadRigConfig, LoadEstimatorConfig and the
// EuRoC / Kalibr importers): the message starts with the path of the broken file.

constexpr const char* kGoodEstimator = R"(frontend:
  clahe: false
  min_distance_px: 30
coordinator:
  total_features: 300
  min_features_per_camera: 30
backend:
  window_size: 10
  max_solver_time_s: 0.04
sequential: true
)";

// Synthetic EuRoC sensor.yaml files (OpenCV's "%YAML:1.0" header, T_BS as an OpenCV matrix).
constexpr const char* kEurocCamera = R"(%YAML:1.0
sensor_type: camera
comment: synthetic camera
T_BS:
  cols: 4
  rows: 4
  data: [0.0, -1.0, 0.0, -0.02, 1.0, 0.0, 0.0, -0.06, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0, 0.0, 1.0]
rate_hz: 20
resolution: [752, 480]
camera_model: pinhole
intrinsics: [458.0, 457.0, 367.0, 248.0]
distortion_model: radial-tangential
distortion_coefficients: [-0.28, 0.07, 0.0002, 0.00002]
)";
constexpr const char* kEurocImu = R"(%YAML:1.0
sensor_type: imu
T_BS:
  cols: 4
  rows: 4
  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
rate_hz: 200
gyroscope_noise_density: 1.7e-04
gyroscope_random_walk: 2.0e-05
accelerometer_noise_density: 2.0e-03
accelerometer_random_walk: 3.0e-03
)";

// Synthetic Kalibr camchain-imucam.yaml (one camera) and imu.yaml.
constexpr const char* kKalibrChain = R"(cam0:
  T_cam_imu:
  - [0.0, 1.0, 0.0, 0.06]
  - [-1.0, 0.0, 0.0, -0.02]
  - [0.0, 0.0, 1.0, -0.01]
  - [0.0, 0.0, 0.0, 1.0]
  camera_model: pinhole
  distortion_coeffs: [-0.28, 0.07, 0.0002, 0.00002]
  distortion_model: radtan
  intrinsics: [458.0, 457.0, 367.0, 248.0]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
  timeshift_cam_imu: 0.001
)";
constexpr const char* kKalibrImu = R"(rostopic: /imu0
update_rate: 200.0
accelerometer_noise_density: 2.0e-3
accelerometer_random_walk: 3.0e-3
gyroscope_noise_density: 1.7e-4
gyroscope_random_walk: 2.0e-5
)";

enum class Loader { kRig, kEstimator, kKalibr, kEuroc };
enum class Edit { kReplace, kDelete, kDirectory };

struct FileCase {
  const char* name;
  Loader loader;
  const char* file;  // the broken file, relative to the case folder; the message starts with it
  Edit edit;
  const char* find;     // kReplace: first occurrence in the good file ...
  const char* replace;  // ... replaced by this
  std::vector<const char*> expect;
};

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

// The good files of each loader, by path relative to the case folder.
std::vector<std::pair<std::string, std::string>> GoodFiles(Loader loader) {
  switch (loader) {
    case Loader::kRig:
      return {{"rig.yaml", kGoodRig}};
    case Loader::kEstimator:
      return {{"estimator.yaml", kGoodEstimator}};
    case Loader::kKalibr:
      return {{"camchain.yaml", kKalibrChain}, {"imu.yaml", kKalibrImu}};
    case Loader::kEuroc:
      return {{"mav0/cam0/sensor.yaml", kEurocCamera}, {"mav0/imu0/sensor.yaml", kEurocImu}};
  }
  return {};
}

void Load(Loader loader, const std::string& dir) {
  switch (loader) {
    case Loader::kRig:
      LoadRigConfig(dir + "/rig.yaml");
      return;
    case Loader::kEstimator:
      LoadEstimatorConfig(dir + "/estimator.yaml");
      return;
    case Loader::kKalibr:
      ImportKalibrRig(dir + "/camchain.yaml", dir + "/imu.yaml");
      return;
    case Loader::kEuroc:
      ImportEurocRig(dir + "/mav0");
      return;
  }
}

TEST(ConfigErrorFiles, GoodFilesAreAccepted) {
  const std::string root = testing::MakeTempDir("config_good_files");
  for (const Loader loader : {Loader::kRig, Loader::kEstimator, Loader::kKalibr, Loader::kEuroc}) {
    const std::string dir = root + "/" + std::to_string(static_cast<int>(loader));
    for (const auto& [file, text] : GoodFiles(loader)) WriteText(dir + "/" + file, text);
    EXPECT_NO_THROW(Load(loader, dir)) << static_cast<int>(loader);
  }
  std::filesystem::remove_all(root);
}

TEST(ConfigErrorFiles, BrokenFilesNameFileKeyAndExpectation) {
  using L = Loader;
  using E = Edit;
  const std::vector<FileCase> cases = {
      // ---- rig.yaml
      {"rig missing", L::kRig, "rig.yaml", E::kDelete, "", "", {": file not found"}},
      {"rig is a folder",
       L::kRig,
       "rig.yaml",
       E::kDirectory,
       "",
       "",
       {": is a directory, expected a YAML file"}},
      {"rig tab indentation",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "  gyro_noise_density:",
       "\tgyro_noise_density:",
       {"YAML syntax error", "line 3 is indented with a tab; YAML indentation must use spaces"}},
      {"rig second document",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "modules:\n",
       "---\nmodules:\n",
       {":9:1: expected one YAML document, got another one here", "'---'"}},
      {"rig binary bytes",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "imu:\n",
       "\x01\x02\x7f:\n",
       {"\\x01\\x02\\x7f: unknown key", "valid keys: imu, modules"}},
      {"rig key with a newline",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "  gravity_magnitude: 9.81",
       "  \"gravity\\nmagnitude\": 9.81",
       {"imu.gravity\\nmagnitude: unknown key 'gravity\\nmagnitude'"}},
      {"width too large for an integer",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "width: 752",
       "width: 1e12",
       {":17:14: modules[0].cam0.width: expected an integer, got the number 1e12"}},
      {"width with unit",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "width: 752",
       "width: 752px",
       {"modules[0].cam0.width: expected an integer, got a string '752px'"}},
      {"negative height",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "height: 480",
       "height: -480",
       {"modules[0].cam0.height: expected an integer > 0 (pixels), got -480"}},
      {"intrinsics as a map",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "[458.654, 457.296, 367.215, 248.375]",
       "{fx: 458.654, fy: 457.296, cx: 367.215, cy: 248.375}",
       {"modules[0].cam0.intrinsics: expected a list of 4 numbers [fx, fy, cx, cy], got a map"}},
      {"id as a map",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "id: down",
       "id: {name: down}",
       {"modules[1].id: expected a string, got a map"}},
      {"type without value",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "type: mono",
       "type:",
       {"modules[2].type: expected a string, got nothing (null)"}},
      {"module as a string",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "  - id: up\n",
       "  - up\n  - id: up\n",
       {"modules[2]: expected a map of keys, got a string 'up'"}},
      {"six radtan coefficients",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "[-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]",
       "[-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.1, 0.2]",
       {"modules[0].cam0", "distortion: expected 0, 4 or 5 coefficients", "got 6"}},
      {"time offset as text",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "t_d: 0.001",
       "t_d: soon",
       {"modules[0].t_d: expected a number, got a string 'soon'"}},
      {"empty folder name",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "folder: cam2",
       "folder: ''",
       {"modules[2].folder: expected a non-empty folder name"}},
      {"camera folder is the IMU folder",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "folder: cam2",
       "folder: imu0",
       {"modules[2].folder: expected a folder used by no other sensor, got 'imu0' twice"}},
      {"list as a key",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "imu:\n",
       "? [a, b]\n: 1\nimu:\n",
       {":1:3: expected a plain key, got a list of 2 items"}},
      {"NaN in a transform",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "      - [0, 0, 1, 0.06]",
       "      - [0, 0, .nan, 0.06]",
       {"modules[2].T_imu_cam[2][2]: expected a finite number", "got the number .nan"}},
      {"infinite IMU rate",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "rate_hz: 200",
       "rate_hz: .inf",
       {":2:12: imu.rate_hz: expected a finite number, got the number .inf"}},
      {"depth on a stereo module",
       L::kRig,
       "rig.yaml",
       E::kReplace,
       "    folder_right: cam1\n",
       "    folder_right: cam1\n    depth: {scale: 0.001}\n",
       {"modules[0].depth: not allowed for a stereo module (only type rgbd has depth parameters)"}},
      // ---- estimator.yaml
      {"estimator missing",
       L::kEstimator,
       "estimator.yaml",
       E::kDelete,
       "",
       "",
       {": file not found"}},
      {"estimator tab indentation",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "  window_size: 10",
       "\twindow_size: 10",
       {"YAML syntax error", "line 8 is indented with a tab"}},
      {"estimator second document",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "backend:\n",
       "---\nbackend:\n",
       {":8:1: expected one YAML document"}},
      {"window size overflows int",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "window_size: 10",
       "window_size: 10000000000",
       {":8:16: backend.window_size: expected an integer, got the number 10000000000"}},
      {"section as a list",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "coordinator:\n  total_features: 300\n  min_features_per_camera: 30\n",
       "coordinator: [300, 30]\n",
       {":4:14: coordinator: expected a map of keys, got a list of 2 items"}},
      {"unknown key in a section",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "  clahe: false",
       "  clahe_enabled: false",
       {":2:3: frontend.clahe_enabled: unknown key 'clahe_enabled'", "valid keys: clahe,"}},
      {"sequential as text",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "sequential: true",
       "sequential: maybe",
       {"sequential: expected true or false, got a string 'maybe'"}},
      {"zero solver time",
       L::kEstimator,
       "estimator.yaml",
       E::kReplace,
       "max_solver_time_s: 0.04",
       "max_solver_time_s: -0.04",
       {"backend.max_solver_time_s: expected a number > 0, got -0.04"}},
      // ---- Kalibr camchain-imucam.yaml + imu.yaml
      {"kalibr without cam0",
       L::kKalibr,
       "camchain.yaml",
       E::kReplace,
       "cam0:",
       "camera0:",
       {"camchain.yaml:1:1: missing required key 'cam0' (Kalibr camchain)"}},
      {"kalibr omni model",
       L::kKalibr,
       "camchain.yaml",
       E::kReplace,
       "camera_model: pinhole",
       "camera_model: omni",
       {"cam0.camera_model: expected camera_model pinhole (vinsm has no omnidirectional"}},
      {"kalibr unknown distortion model",
       L::kKalibr,
       "camchain.yaml",
       E::kReplace,
       "distortion_model: radtan",
       "distortion_model: fov",
       {"cam0.distortion_model: expected distortion_model radtan, equidistant or none, got a "
        "string 'fov'"}},
      {"kalibr resolution with one number",
       L::kKalibr,
       "camchain.yaml",
       E::kReplace,
       "resolution: [752, 480]",
       "resolution: [752]",
       {"cam0.resolution: expected a list of 2 integers [width, height], got a list of 1 items"}},
      {"kalibr without T_cam_imu",
       L::kKalibr,
       "camchain.yaml",
       E::kReplace,
       "  T_cam_imu:\n",
       "  T_imu_cam:\n",
       {"cam0: missing required key 'T_cam_imu'"}},
      {"kalibr scaled rotation",
       L::kKalibr,
       "camchain.yaml",
       E::kReplace,
       "[0.0, 0.0, 1.0, -0.01]",
       "[0.0, 0.0, 2.0, -0.01]",
       {"cam0.T_cam_imu: expected a 4x4 rigid transform (rotation part not orthonormal"}},
      {"kalibr imu without rate",
       L::kKalibr,
       "imu.yaml",
       E::kReplace,
       "update_rate: 200.0",
       "rate: 200.0",
       {"imu.yaml:1:1: missing required key 'update_rate'"}},
      {"kalibr imu noise as text",
       L::kKalibr,
       "imu.yaml",
       E::kReplace,
       "accelerometer_noise_density: 2.0e-3",
       "accelerometer_noise_density: low",
       {"accelerometer_noise_density: expected a number, got a string 'low'"}},
      {"kalibr imu file missing", L::kKalibr, "imu.yaml", E::kDelete, "", "", {": file not found"}},
      // ---- EuRoC sensor.yaml
      {"euroc 3x4 T_BS",
       L::kEuroc,
       "mav0/cam0/sensor.yaml",
       E::kReplace,
       "  rows: 4",
       "  rows: 3",
       {"T_BS: expected a 4x4 matrix (rows: 4, cols: 4), got 3x4"}},
      {"euroc T_BS with 15 numbers",
       L::kEuroc,
       "mav0/cam0/sensor.yaml",
       E::kReplace,
       "0.0, 0.0, 0.0, 1.0]",
       "0.0, 0.0, 1.0]",
       {"T_BS.data: expected a list of 16 numbers (row-major 4x4), got a list of 15 items"}},
      {"euroc camera file of an IMU",
       L::kEuroc,
       "mav0/cam0/sensor.yaml",
       E::kReplace,
       "sensor_type: camera",
       "sensor_type: imu",
       {"sensor_type: expected sensor_type camera, got a string 'imu'"}},
      {"euroc unknown distortion",
       L::kEuroc,
       "mav0/cam0/sensor.yaml",
       E::kReplace,
       "distortion_model: radial-tangential",
       "distortion_model: fisheye",
       {"distortion_model: expected distortion_model radial-tangential or equidistant"}},
      {"euroc imu without rate",
       L::kEuroc,
       "mav0/imu0/sensor.yaml",
       E::kReplace,
       "rate_hz: 200\n",
       "",
       {"missing required key 'rate_hz'"}},
      {"euroc negative noise",
       L::kEuroc,
       "mav0/imu0/sensor.yaml",
       E::kReplace,
       "gyroscope_noise_density: 1.7e-04",
       "gyroscope_noise_density: -1.7e-04",
       {"imu.gyro_noise_density: expected a number > 0"}},
  };
  ASSERT_GE(cases.size(), 30u);
  const std::string root = testing::MakeTempDir("config_error_files");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const FileCase& c = cases[i];
    SCOPED_TRACE(c.name);
    const std::string dir = root + "/" + std::to_string(i);
    for (const auto& [file, good] : GoodFiles(c.loader)) {
      std::string text = good;
      if (file == c.file && c.edit == Edit::kReplace) {
        const std::size_t pos = text.find(c.find);
        ASSERT_NE(pos, std::string::npos) << "'" << c.find << "' not in the good " << file;
        text.replace(pos, std::string(c.find).size(), c.replace);
      }
      if (file == c.file && c.edit == Edit::kDirectory) {
        std::filesystem::create_directories(dir + "/" + file);
      } else if (file != c.file || c.edit != Edit::kDelete) {
        WriteText(dir + "/" + file, text);
      }
    }
    const std::string path = dir + "/" + c.file;
    try {
      Load(c.loader, dir);
      ADD_FAILURE() << c.name << ": accepted";
    } catch (const Error& e) {
      const std::string msg = e.what();
      // Rig-level checks after an import name the imported folder or camchain, not the file.
      const bool names_file = msg.rfind(path, 0) == 0;
      const bool names_import =
          (c.loader == Loader::kEuroc && msg.rfind(dir + "/mav0", 0) == 0) ||
          (c.loader == Loader::kKalibr && msg.rfind(dir + "/camchain", 0) == 0);
      EXPECT_TRUE(names_file || names_import) << "message does not start with the file: " << msg;
      for (const char* s : c.expect) {
        EXPECT_NE(msg.find(s), std::string::npos) << "'" << s << "' not in: " << msg;
      }
      EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
    }
  }
  std::filesystem::remove_all(root);
}

// Inputs found by fuzz/fuzz_rig_yaml and fuzz/fuzz_estimator_yaml (docs/RELIABILITY.md): the
// messages quoted raw control characters of the input (a newline in a key, a byte after a
// backslash in yaml-cpp's "unknown escape character" message) and so were not one line.
TEST(ConfigErrors, FuzzFoundMessagesWithControlCharactersAreOneLine) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {std::string("\0\0\0\0\0\0\0\n\xff[", 10), "rig.yaml"},
      {std::string("fro\x14\0nend:\ncoord1e308p: ~\ne{k}\n", 31), "estimator.yaml"},
      {"\"fro\\nend\": 1\n", "estimator.yaml"},
      {"imu:\n  \"rate\\r\\thz\": 200\n", "rig.yaml"},
  };
  for (const auto& [text, file] : cases) {
    try {
      if (file == "rig.yaml") {
        ParseRigConfig(text, file);
      } else {
        ParseEstimatorConfig(text, file);
      }
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(file, 0), 0u) << msg;
      for (const char c : msg) {
        EXPECT_TRUE(static_cast<unsigned char>(c) >= 0x20 && c != 0x7f)
            << "control char in: " << msg;
      }
    }
  }
}

// Found by fuzz/fuzz_rig_yaml while ParseYamlText used YAML::LoadAll to find second documents:
// yaml-cpp 0.7's LoadAll never returns on these texts. A hang fails this test by ctest timeout.
TEST(ConfigErrors, FuzzFoundTextsThatHungTheDocumentCountTerminate) {
  const std::vector<std::string> texts = {", ",
                                          std::string(",%YA\n0-.-\x10\0\xff\t\xff\xfftlkoqi", 21)};
  for (const std::string& text : texts) {
    EXPECT_THROW(ParseRigConfig(text, "rig.yaml"), Error);
    try {  // yaml-cpp reads some of these as an empty document: all defaults
      ParseEstimatorConfig(text, "estimator.yaml");
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("estimator.yaml", 0), 0u) << e.what();
    }
  }
  // Second documents are still found, by their '---' / '...' lines.
  EXPECT_THROW(ParseEstimatorConfig("backend: {}\n...\nsequential: true\n", "e.yaml"), Error);
  EXPECT_NO_THROW(ParseEstimatorConfig("# c\n%YAML 1.2\n---\nbackend: {}\n---\n...\n", "e.yaml"));
}

}  // namespace
}  // namespace vinsm
