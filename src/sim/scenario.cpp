#include "vinsm/sim/scenario.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "sim_presets.h"
#include "vinsm/core/error.h"

namespace vinsm::sim {
namespace {

namespace fs = std::filesystem;

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// Context for messages: "FILE: key.path (line N)".
class Ctx {
 public:
  Ctx(std::string source, std::string path) : source_(std::move(source)), path_(std::move(path)) {}
  Ctx operator[](const std::string& key) const {
    return Ctx(source_, path_.empty() ? key : path_ + "." + key);
  }
  Ctx At(std::size_t i) const { return Ctx(source_, fmt::format("{}[{}]", path_, i)); }
  [[noreturn]] void Fail(const YAML::Node& node, const std::string& expectation) const {
    const int line = node.IsDefined() ? node.Mark().line : -1;
    if (line >= 0) {
      throw Error(fmt::format("{}: {} (line {}): {}", source_, path_, line + 1, expectation));
    }
    throw Error(fmt::format("{}: {}: {}", source_, path_, expectation));
  }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
  std::string path_;
};

void CheckKeys(const YAML::Node& node, const Ctx& ctx, const std::set<std::string>& allowed) {
  if (!node.IsMap()) ctx.Fail(node, "expected a mapping");
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (allowed.count(key) == 0) {
      std::string list;
      for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
      ctx[key].Fail(kv.first, "unknown key (expected one of: " + list + ")");
    }
  }
}

template <typename T>
T Get(const YAML::Node& node, const Ctx& ctx, const char* what) {
  if (!node.IsScalar()) ctx.Fail(node, std::string("expected ") + what);
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    ctx.Fail(node, std::string("expected ") + what + ", got '" + node.Scalar() + "'");
  }
}

double GetDouble(const YAML::Node& node, const Ctx& ctx) {
  const double v = Get<double>(node, ctx, "a number");
  if (!std::isfinite(v)) ctx.Fail(node, "expected a finite number");
  return v;
}

double Opt(const YAML::Node& map, const std::string& key, const Ctx& ctx, double fallback) {
  const YAML::Node n = map[key];
  return n ? GetDouble(n, ctx[key]) : fallback;
}

double OptInRange(const YAML::Node& map, const std::string& key, const Ctx& ctx, double fallback,
                  double lo, double hi) {
  const double v = Opt(map, key, ctx, fallback);
  if (v < lo || v > hi) {
    ctx[key].Fail(map[key], fmt::format("expected a value in [{}, {}], got {}", lo, hi, v));
  }
  return v;
}

std::vector<double> GetNumbers(const YAML::Node& node, const Ctx& ctx, std::size_t min_n,
                               std::size_t max_n) {
  if (!node.IsSequence() || node.size() < min_n || node.size() > max_n) {
    ctx.Fail(node, min_n == max_n
                       ? fmt::format("expected a list of {} numbers", min_n)
                       : fmt::format("expected a list of {} to {} numbers", min_n, max_n));
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < node.size(); ++i) out.push_back(GetDouble(node[i], ctx.At(i)));
  return out;
}

Eigen::Vector3d GetVec3(const YAML::Node& node, const Ctx& ctx) {
  const std::vector<double> v = GetNumbers(node, ctx, 3, 3);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

// 16 numbers row-major, or 4 rows of 4 numbers (as in rig.yaml).
Pose3 GetTransform(const YAML::Node& node, const Ctx& ctx) {
  std::vector<double> v;
  if (node.IsSequence() && node.size() == 4 && node[0].IsSequence()) {
    for (std::size_t r = 0; r < 4; ++r) {
      const std::vector<double> row = GetNumbers(node[r], ctx.At(r), 4, 4);
      v.insert(v.end(), row.begin(), row.end());
    }
  } else {
    v = GetNumbers(node, ctx, 16, 16);
  }
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) = v[static_cast<std::size_t>(4 * r + c)];
  }
  if (!IsRotationMatrix(T.topLeftCorner<3, 3>(), 1e-6) ||
      (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    ctx.Fail(node, "expected a 4x4 rigid transform, row-major (rotation block not orthonormal)");
  }
  return Pose3::FromMatrix(T);
}

bool GetBool(const YAML::Node& map, const std::string& key, const Ctx& ctx, bool fallback) {
  const YAML::Node n = map[key];
  return n ? Get<bool>(n, ctx[key], "true or false") : fallback;
}

// Camera orientation in the body frame (x forward, y left, z up): camera z is the optical axis,
// x right and y down in the image.
Eigen::Matrix3d FacingRotation(const std::string& facing, const YAML::Node& node, const Ctx& ctx) {
  Eigen::Vector3d x, y, z;
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(),
                        ez = Eigen::Vector3d::UnitZ();
  if (facing == "front") {
    z = ex, x = -ey;
  } else if (facing == "back") {
    z = -ex, x = ey;
  } else if (facing == "left") {
    z = ey, x = ex;
  } else if (facing == "right") {
    z = -ey, x = -ex;
  } else if (facing == "top") {
    z = ez, x = -ey;
  } else if (facing == "down") {
    z = -ez, x = -ey;
  } else {
    ctx.Fail(node, "expected one of front, back, left, right, top, down; got '" + facing + "'");
  }
  y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

CameraIntrinsics ParseIntrinsics(const YAML::Node& node, const Ctx& ctx,
                                 const CameraIntrinsics* base) {
  CameraIntrinsics in = base ? *base : CameraIntrinsics{};
  if (node["model"]) in.model = Get<std::string>(node["model"], ctx["model"], "a model name");
  if (!base || node["width"]) {
    if (!node["width"]) ctx.Fail(node, "missing key 'width'");
    in.width = Get<int>(node["width"], ctx["width"], "an integer");
  }
  if (!base || node["height"]) {
    if (!node["height"]) ctx.Fail(node, "missing key 'height'");
    in.height = Get<int>(node["height"], ctx["height"], "an integer");
  }
  if (in.width < 8 || in.height < 8 || in.width > 8192 || in.height > 8192) {
    ctx.Fail(node,
             fmt::format("expected an image size in [8, 8192], got {}x{}", in.width, in.height));
  }
  if (node["hfov_deg"]) {
    const double hfov = OptInRange(node, "hfov_deg", ctx, 90.0, 10.0, 170.0);
    in.fx = in.fy = 0.5 * in.width / std::tan(0.5 * hfov * kDegToRad);
    in.cx = 0.5 * (in.width - 1);
    in.cy = 0.5 * (in.height - 1);
  } else if (node["intrinsics"] || !base) {
    if (!node["intrinsics"])
      ctx.Fail(node, "missing key 'intrinsics' [fx, fy, cx, cy] (or hfov_deg)");
    const std::vector<double> k = GetNumbers(node["intrinsics"], ctx["intrinsics"], 4, 4);
    in.fx = k[0];
    in.fy = k[1];
    in.cx = k[2];
    in.cy = k[3];
  }
  if (in.fx <= 0.0 || in.fy <= 0.0) ctx.Fail(node, "expected positive focal lengths");
  if (node["distortion"]) in.distortion = GetNumbers(node["distortion"], ctx["distortion"], 0, 8);
  return in;
}

CameraTiming ParseTiming(const YAML::Node& node, const Ctx& ctx, double default_rate) {
  CameraTiming t;
  t.rate_hz = OptInRange(node, "rate_hz", ctx, default_rate, 0.1, 1000.0);
  t.phase_s = OptInRange(node, "phase", ctx, 0.0, 0.0, 10.0);
  t.clock_ppm = OptInRange(node, "clock_ppm", ctx, 0.0, -1e4, 1e4);
  t.jitter_s = OptInRange(node, "jitter", ctx, 0.0, 0.0, 0.1 / t.rate_hz);
  t.true_t_d = OptInRange(node, "t_d", ctx, 0.0, -0.5, 0.5);
  t.drop_probability = OptInRange(node, "drop_probability", ctx, 0.0, 0.0, 0.99);
  return t;
}

RenderOptions ParseRender(const YAML::Node& node, const Ctx& ctx, const RenderOptions& base) {
  RenderOptions r = base;
  if (!node) return r;
  CheckKeys(node, ctx, {"noise_sigma", "exposure_gain", "supersample"});
  r.noise_sigma = OptInRange(node, "noise_sigma", ctx, r.noise_sigma, 0.0, 50.0);
  r.exposure_gain = OptInRange(node, "exposure_gain", ctx, r.exposure_gain, 0.05, 20.0);
  r.supersample = static_cast<int>(OptInRange(node, "supersample", ctx, r.supersample, 1.0, 4.0));
  return r;
}

const std::set<std::string> kTimingKeys = {"rate_hz", "phase", "clock_ppm",
                                           "jitter",  "t_d",   "drop_probability"};

// One module of the compact rig description.
void ParseCompactCamera(const YAML::Node& node, const Ctx& ctx, const RenderOptions& render_base,
                        int* cam_folder, int* depth_folder, Scenario* s) {
  std::set<std::string> keys = {
      "id",       "type",       "facing",     "position", "T_imu_cam",  "model", "width", "height",
      "hfov_deg", "intrinsics", "distortion", "baseline", "T_imu_cam1", "cam1",  "depth", "render"};
  keys.insert(kTimingKeys.begin(), kTimingKeys.end());
  CheckKeys(node, ctx, keys);
  ModuleCalib m;
  if (!node["id"]) ctx.Fail(node, "missing key 'id'");
  m.id = Get<std::string>(node["id"], ctx["id"], "a module id");
  const std::string type =
      node["type"] ? Get<std::string>(node["type"], ctx["type"], "mono, stereo or rgbd") : "mono";
  if (type == "mono") {
    m.type = ModuleType::kMono;
  } else if (type == "stereo") {
    m.type = ModuleType::kStereo;
  } else if (type == "rgbd") {
    m.type = ModuleType::kRgbd;
  } else {
    ctx["type"].Fail(node["type"], "expected mono, stereo or rgbd, got '" + type + "'");
  }
  m.cam0 = ParseIntrinsics(node, ctx, nullptr);

  if (node["T_imu_cam"]) {
    if (node["facing"] || node["position"]) {
      ctx.Fail(node, "give either T_imu_cam or facing/position, not both");
    }
    m.T_imu_cam = GetTransform(node["T_imu_cam"], ctx["T_imu_cam"]);
  } else {
    if (!node["facing"]) ctx.Fail(node, "missing key 'facing' (or T_imu_cam)");
    const Eigen::Matrix3d R =
        FacingRotation(Get<std::string>(node["facing"], ctx["facing"], "a direction"),
                       node["facing"], ctx["facing"]);
    const Eigen::Vector3d p =
        node["position"] ? GetVec3(node["position"], ctx["position"]) : Eigen::Vector3d::Zero();
    m.T_imu_cam = Pose3(Eigen::Quaterniond(R), p);
  }

  const CameraTiming timing = ParseTiming(node, ctx, 20.0);
  m.rate_hz = timing.rate_hz;
  m.t_d = timing.true_t_d;

  m.folder = fmt::format("cam{}", (*cam_folder)++);
  m.image_topic = "/" + m.folder + "/image_raw";
  if (m.type == ModuleType::kStereo) {
    if (node["cam1"]) {
      CheckKeys(node["cam1"], ctx["cam1"],
                {"model", "width", "height", "hfov_deg", "intrinsics", "distortion"});
      m.cam1 = ParseIntrinsics(node["cam1"], ctx["cam1"], &m.cam0);
    } else {
      m.cam1 = m.cam0;
    }
    if (node["T_imu_cam1"]) {
      m.T_imu_cam1 = GetTransform(node["T_imu_cam1"], ctx["T_imu_cam1"]);
    } else {
      const double baseline = OptInRange(node, "baseline", ctx, 0.1, 0.01, 2.0);
      m.T_imu_cam1 =
          m.T_imu_cam * Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(baseline, 0.0, 0.0));
    }
    m.folder_right = fmt::format("cam{}", (*cam_folder)++);
    m.image_topic_right = "/" + m.folder_right + "/image_raw";
  } else if (node["cam1"] || node["T_imu_cam1"] || node["baseline"]) {
    ctx.Fail(node, "cam1, T_imu_cam1 and baseline are for stereo modules only");
  }
  if (m.type == ModuleType::kRgbd) {
    const YAML::Node d = node["depth"];
    if (d) {
      CheckKeys(d, ctx["depth"], {"scale", "min_m", "max_m", "noise_sigma_m"});
      m.depth.scale = OptInRange(d, "scale", ctx["depth"], m.depth.scale, 1e-5, 0.1);
      m.depth.min_m = OptInRange(d, "min_m", ctx["depth"], m.depth.min_m, 0.0, 100.0);
      m.depth.max_m = OptInRange(d, "max_m", ctx["depth"], m.depth.max_m, 0.0, 100.0);
      m.depth.noise_sigma_m =
          OptInRange(d, "noise_sigma_m", ctx["depth"], m.depth.noise_sigma_m, 0.0, 1.0);
    }
    m.depth_folder = fmt::format("depth{}", (*depth_folder)++);
    m.depth_topic = "/" + m.depth_folder + "/image_raw";
  } else if (node["depth"]) {
    ctx.Fail(node, "depth is for rgbd modules only");
  }
  s->rig.modules.push_back(m);
  s->timing.push_back(timing);
  s->render.push_back(ParseRender(node["render"], ctx["render"], render_base));
}

void ParseImu(const YAML::Node& node, const Ctx& ctx, Scenario* s) {
  if (!node) return;
  CheckKeys(node, ctx,
            {"rate_hz", "gyro_noise_density", "gyro_random_walk", "accel_noise_density",
             "accel_random_walk", "noise", "bias_walk", "noise_scale", "initial_gyro_bias",
             "initial_accel_bias"});
  ImuCalib& imu = s->rig.imu;
  imu.rate_hz = OptInRange(node, "rate_hz", ctx, imu.rate_hz, 50.0, 2000.0);
  imu.gyro_noise_density =
      OptInRange(node, "gyro_noise_density", ctx, imu.gyro_noise_density, 0.0, 1.0);
  imu.gyro_random_walk = OptInRange(node, "gyro_random_walk", ctx, imu.gyro_random_walk, 0.0, 1.0);
  imu.accel_noise_density =
      OptInRange(node, "accel_noise_density", ctx, imu.accel_noise_density, 0.0, 10.0);
  imu.accel_random_walk =
      OptInRange(node, "accel_random_walk", ctx, imu.accel_random_walk, 0.0, 10.0);
  s->imu.white_noise = GetBool(node, "noise", ctx, s->imu.white_noise);
  s->imu.bias_walk = GetBool(node, "bias_walk", ctx, s->imu.bias_walk);
  s->imu.noise_scale = OptInRange(node, "noise_scale", ctx, s->imu.noise_scale, 0.0, 100.0);
  if (node["initial_gyro_bias"]) {
    s->imu.initial_gyro_bias = GetVec3(node["initial_gyro_bias"], ctx["initial_gyro_bias"]);
  }
  if (node["initial_accel_bias"]) {
    s->imu.initial_accel_bias = GetVec3(node["initial_accel_bias"], ctx["initial_accel_bias"]);
  }
}

void ParseScene(const YAML::Node& node, const Ctx& ctx, Scenario* s) {
  if (!node) return;
  CheckKeys(node, ctx,
            {"kind", "min_corner", "max_corner", "auto_bounds", "margin", "pipe_radius",
             "pipe_axis_point", "num_obstacles", "keep_clear_radius", "poor_surfaces", "poor_boxes",
             "seed", "texels_per_metre"});
  SceneSpec& sc = s->scene;
  if (node["kind"]) sc.kind = Get<std::string>(node["kind"], ctx["kind"], "a scene kind");
  if (node["min_corner"]) sc.min_corner = GetVec3(node["min_corner"], ctx["min_corner"]);
  if (node["max_corner"]) sc.max_corner = GetVec3(node["max_corner"], ctx["max_corner"]);
  s->scene_auto_bounds = GetBool(node, "auto_bounds", ctx, s->scene_auto_bounds);
  if (node["margin"]) s->scene_margin_m = GetVec3(node["margin"], ctx["margin"]);
  sc.pipe_radius = OptInRange(node, "pipe_radius", ctx, sc.pipe_radius, 0.05, 100.0);
  if (node["pipe_axis_point"]) {
    sc.pipe_axis_point = GetVec3(node["pipe_axis_point"], ctx["pipe_axis_point"]);
  }
  sc.num_obstacles =
      static_cast<int>(OptInRange(node, "num_obstacles", ctx, sc.num_obstacles, 0, 1000));
  sc.keep_clear_radius =
      OptInRange(node, "keep_clear_radius", ctx, sc.keep_clear_radius, 0.0, 100.0);
  if (const YAML::Node ps = node["poor_surfaces"]) {
    if (!ps.IsSequence()) ctx["poor_surfaces"].Fail(ps, "expected a list of surface names");
    for (std::size_t i = 0; i < ps.size(); ++i) {
      sc.poor_surfaces.push_back(Get<std::string>(ps[i], ctx["poor_surfaces"].At(i), "a name"));
    }
  }
  if (const YAML::Node pb = node["poor_boxes"]) {
    if (!pb.IsSequence()) ctx["poor_boxes"].Fail(pb, "expected a list of [x0,y0,z0,x1,y1,z1]");
    for (std::size_t i = 0; i < pb.size(); ++i) {
      const std::vector<double> v = GetNumbers(pb[i], ctx["poor_boxes"].At(i), 6, 6);
      sc.poor_boxes.emplace_back(Eigen::Vector3d(v[0], v[1], v[2]),
                                 Eigen::Vector3d(v[3], v[4], v[5]));
    }
  }
  if (node["seed"]) sc.seed = Get<std::uint64_t>(node["seed"], ctx["seed"], "an unsigned integer");
  sc.texels_per_metre =
      OptInRange(node, "texels_per_metre", ctx, sc.texels_per_metre, 1.0, 10000.0);
}

void ParseTrajectory(const YAML::Node& node, const Ctx& ctx, const std::string& base_dir,
                     Scenario* s) {
  if (!node) return;  // real-motion scenario: the sequence comes from the command line
  CheckKeys(node, ctx, {"waypoints", "motion"});
  if (node["motion"]) {
    if (node["waypoints"]) ctx.Fail(node, "give either waypoints or motion, not both");
    const std::string dir = Get<std::string>(node["motion"], ctx["motion"], "a folder");
    s->motion_dir = fs::path(dir).is_absolute() || dir.empty() || base_dir.empty()
                        ? dir
                        : (fs::path(base_dir) / dir).string();
    return;
  }
  const YAML::Node wps = node["waypoints"];
  if (!wps || !wps.IsSequence()) {
    ctx["waypoints"].Fail(wps, "expected a list of [t, x, y, z, yaw_deg(, pitch_deg, roll_deg)]");
  }
  for (std::size_t i = 0; i < wps.size(); ++i) {
    const std::vector<double> v = GetNumbers(wps[i], ctx["waypoints"].At(i), 5, 7);
    Waypoint w;
    w.t = v[0];
    w.p_w = Eigen::Vector3d(v[1], v[2], v[3]);
    w.yaw = v[4] * kDegToRad;
    if (v.size() > 5) w.pitch = v[5] * kDegToRad;
    if (v.size() > 6) w.roll = v[6] * kDegToRad;
    s->waypoints.push_back(w);
  }
  // Validates ordering and counts with the same messages the flight would raise later.
  WaypointTrajectory check(s->waypoints, ctx.source() + ": trajectory.waypoints");
  (void)check;
}

void ParseFaults(const YAML::Node& node, const Ctx& ctx, Scenario* s) {
  if (!node) return;
  if (!node.IsSequence()) ctx.Fail(node, "expected a list of {t, camera, event}");
  for (std::size_t i = 0; i < node.size(); ++i) {
    const Ctx c = ctx.At(i);
    CheckKeys(node[i], c, {"t", "camera", "event"});
    FaultEvent e;
    if (!node[i]["t"] || !node[i]["camera"] || !node[i]["event"]) {
      c.Fail(node[i], "expected keys t, camera and event");
    }
    e.t = GetDouble(node[i]["t"], c["t"]);
    if (e.t < 0.0) c["t"].Fail(node[i]["t"], "expected a time >= 0");
    const std::string cam = Get<std::string>(node[i]["camera"], c["camera"], "a module id");
    e.module = s->rig.ModuleIndex(cam);
    if (e.module < 0) c["camera"].Fail(node[i]["camera"], "no module with id '" + cam + "'");
    const std::string ev = Get<std::string>(node[i]["event"], c["event"], "an event");
    if (ev == "cover") {
      e.kind = FaultKind::kCover;
    } else if (ev == "uncover") {
      e.kind = FaultKind::kUncover;
    } else if (ev == "unplug") {
      e.kind = FaultKind::kUnplug;
    } else if (ev == "plug") {
      e.kind = FaultKind::kPlug;
    } else {
      c["event"].Fail(node[i]["event"],
                      "expected cover, uncover, unplug or plug, got '" + ev + "'");
    }
    s->faults.push_back(e);
  }
  std::stable_sort(s->faults.begin(), s->faults.end(),
                   [](const FaultEvent& a, const FaultEvent& b) { return a.t < b.t; });
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open scenario file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

const char* ToString(FaultKind kind) {
  switch (kind) {
    case FaultKind::kCover:
      return "cover";
    case FaultKind::kUncover:
      return "uncover";
    case FaultKind::kUnplug:
      return "unplug";
    case FaultKind::kPlug:
      return "plug";
  }
  return "?";
}

FaultState FaultStateAt(const std::vector<FaultEvent>& faults, int module, double t) {
  FaultState state;
  for (const FaultEvent& e : faults) {
    if (e.t > t) break;
    if (e.module != module) continue;
    switch (e.kind) {
      case FaultKind::kCover:
        state.covered = true;
        break;
      case FaultKind::kUncover:
        state.covered = false;
        break;
      case FaultKind::kUnplug:
        state.unplugged = true;
        break;
      case FaultKind::kPlug:
        state.unplugged = false;
        break;
    }
  }
  return state;
}

Scenario ParseScenario(const std::string& yaml_text, const std::string& source,
                       const std::string& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw Error(fmt::format("{}: invalid YAML: {}", source, e.what()));
  }
  const Ctx ctx(source, "");
  if (!root.IsMap()) throw Error(source + ": expected a YAML mapping at the top level");
  CheckKeys(
      root, Ctx(source, "<top>"),
      {"name", "description", "duration", "seed", "start_ns", "scene", "imu", "cameras", "rig",
       "rig_file", "timing", "render", "trajectory", "faults", "given_rig", "estimator"});
  Scenario s;
  s.source = source;
  s.name = root["name"] ? Get<std::string>(root["name"], ctx["name"], "a name")
                        : fs::path(source).stem().string();
  if (root["duration"]) s.duration_s = OptInRange(root, "duration", ctx, 0.0, 0.1, 36000.0);
  if (root["seed"]) s.seed = Get<std::uint64_t>(root["seed"], ctx["seed"], "an unsigned integer");
  if (root["start_ns"]) {
    s.start_ns = Get<std::int64_t>(root["start_ns"], ctx["start_ns"], "an integer (ns)");
  }
  ParseScene(root["scene"], ctx["scene"], &s);

  const RenderOptions render_base = ParseRender(root["render"], ctx["render"], RenderOptions{});
  const int rig_sources =
      (root["cameras"] ? 1 : 0) + (root["rig"] ? 1 : 0) + (root["rig_file"] ? 1 : 0);
  if (rig_sources != 1) {
    throw Error(source +
                ": expected exactly one of 'cameras' (compact rig), 'rig' (embedded "
                "rig.yaml) or 'rig_file'");
  }
  if (root["cameras"]) {
    const YAML::Node cams = root["cameras"];
    if (!cams.IsSequence() || cams.size() == 0) {
      ctx["cameras"].Fail(cams, "expected a non-empty list of camera modules");
    }
    int cam_folder = 0, depth_folder = 0;
    for (std::size_t i = 0; i < cams.size(); ++i) {
      ParseCompactCamera(cams[i], ctx["cameras"].At(i), render_base, &cam_folder, &depth_folder,
                         &s);
    }
    if (root["timing"]) {
      throw Error(source + ": 'timing' is for rig/rig_file; give timing keys in each camera");
    }
  } else {
    if (root["rig"]) {
      YAML::Emitter out;
      out << root["rig"];
      s.rig = ParseRigConfig(out.c_str(), source + ": rig");
    } else {
      std::string path = Get<std::string>(root["rig_file"], ctx["rig_file"], "a path");
      if (!fs::path(path).is_absolute() && !base_dir.empty()) {
        path = (fs::path(base_dir) / path).string();
      }
      s.rig = LoadRigConfig(path);
    }
    const YAML::Node timing = root["timing"];
    if (timing && !timing.IsMap())
      ctx["timing"].Fail(timing, "expected a mapping module id -> timing");
    for (const ModuleCalib& m : s.rig.modules) {
      const YAML::Node t = timing ? timing[m.id] : YAML::Node();
      const Ctx tc = ctx["timing"][m.id];
      YAML::Node with_defaults = t ? YAML::Clone(t) : YAML::Node(YAML::NodeType::Map);
      std::set<std::string> keys = kTimingKeys;
      keys.insert("render");
      CheckKeys(with_defaults, tc, keys);
      if (!with_defaults["t_d"]) with_defaults["t_d"] = m.t_d;
      s.timing.push_back(ParseTiming(with_defaults, tc, m.rate_hz));
      s.render.push_back(ParseRender(with_defaults["render"], tc["render"], render_base));
    }
    if (timing) {
      for (const auto& kv : timing) {
        const std::string id = kv.first.as<std::string>();
        if (s.rig.ModuleIndex(id) < 0) {
          ctx["timing"].Fail(kv.first, "no module with id '" + id + "' in the rig");
        }
      }
    }
    for (std::size_t i = 0; i < s.rig.modules.size(); ++i) {
      s.rig.modules[i].t_d = s.timing[i].true_t_d;
    }
  }
  ParseImu(root["imu"], ctx["imu"], &s);
  ValidateRigConfig(s.rig);

  ParseTrajectory(root["trajectory"], ctx["trajectory"], base_dir, &s);
  ParseFaults(root["faults"], ctx["faults"], &s);

  if (const YAML::Node g = root["given_rig"]) {
    CheckKeys(g, ctx["given_rig"],
              {"t_d", "extrinsic_rotation_error_deg", "extrinsic_translation_error_m"});
    if (g["t_d"]) s.given_t_d = OptInRange(g, "t_d", ctx["given_rig"], 0.0, -0.5, 0.5);
    s.extrinsic_rotation_error_deg =
        OptInRange(g, "extrinsic_rotation_error_deg", ctx["given_rig"], 0.0, 0.0, 30.0);
    s.extrinsic_translation_error_m =
        OptInRange(g, "extrinsic_translation_error_m", ctx["given_rig"], 0.0, 0.0, 1.0);
  }

  if (const YAML::Node e = root["estimator"]) {
    YAML::Emitter out;
    out << e;
    s.estimator = ParseEstimatorConfig(out.c_str(), source + ": estimator");
  }
  ValidateEstimatorConfig(s.estimator);
  ValidateAgainstRig(s.estimator, static_cast<int>(s.rig.modules.size()));
  return s;
}

std::vector<std::string> PresetNames() {
  std::vector<std::string> names;
  for (std::size_t i = 0; i < internal::kNumEmbeddedPresets; ++i) {
    names.emplace_back(internal::kEmbeddedPresets[i].name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::optional<std::string> PresetText(const std::string& name) {
  for (std::size_t i = 0; i < internal::kNumEmbeddedPresets; ++i) {
    if (name == internal::kEmbeddedPresets[i].name)
      return std::string(internal::kEmbeddedPresets[i].text);
  }
  return std::nullopt;
}

Scenario LoadScenario(const std::string& name_or_path) {
  const bool looks_like_file = name_or_path.find('/') != std::string::npos ||
                               fs::path(name_or_path).extension() == ".yaml" ||
                               fs::path(name_or_path).extension() == ".yml";
  if (!looks_like_file) {
    if (const std::optional<std::string> text = PresetText(name_or_path)) {
      return ParseScenario(*text, "preset " + name_or_path, fs::current_path().string());
    }
    if (!fs::exists(name_or_path)) {
      std::string list;
      for (const std::string& n : PresetNames()) list += (list.empty() ? "" : ", ") + n;
      throw Error("scenario '" + name_or_path + "': no such preset (" + list +
                  ") and no such file");
    }
  }
  const std::string text = ReadFile(name_or_path);
  return ParseScenario(text, name_or_path, fs::path(name_or_path).parent_path().string());
}

}  // namespace vinsm::sim
