// Renderer throughput: 640x480 pinhole-radtan frames per second of every default scene, one
// thread per render (the simulator renders frames in parallel itself), with depth; `fps` is per
// CPU second. Scene building and PNG encoding of a frame are timed separately.

#include <cmath>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/imgcodecs.hpp>

#include "vinsm/camera/camera_model.h"
#include "vinsm/sim/scene.h"

namespace {

using vinsm::sim::SceneSpec;

std::unique_ptr<vinsm::CameraModel> Camera() {
  vinsm::CameraIntrinsics in;
  in.model = "pinhole-radtan";
  in.width = 640;
  in.height = 480;
  in.fx = 458.6;
  in.fy = 457.3;
  in.cx = 321.2;
  in.cy = 238.4;
  in.distortion = {-0.283, 0.0739, 1.9e-4, 1.8e-5};
  return vinsm::MakeCameraModel(in, "bench");
}

SceneSpec Spec(const std::string& kind) {
  SceneSpec spec;
  spec.kind = kind;
  if (kind == "hall") {
    spec.min_corner = {-15.0, -12.0, 0.0};
    spec.max_corner = {15.0, 12.0, 8.0};
    spec.num_obstacles = 12;
  } else if (kind == "vent_pipe") {
    spec.min_corner = {-10.0, -1.0, 0.0};
    spec.max_corner = {10.0, 1.0, 2.0};
    spec.pipe_axis_point = {0.0, 0.0, 1.2};
  }
  return spec;
}

/// Poses along a loop through the middle of the scene, looking around.
std::vector<vinsm::Pose3> Poses(const std::string& kind) {
  std::vector<vinsm::Pose3> poses;
  const double radius = kind == "vent_pipe" ? 0.2 : 1.2;
  for (int k = 0; k < 32; ++k) {
    const double a = 2.0 * M_PI * k / 32.0;
    const Eigen::Vector3d p =
        kind == "vent_pipe"
            ? Eigen::Vector3d(-5.0 + 0.3 * k, radius * std::cos(a), 1.2 + radius * std::sin(a))
            : Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 1.4);
    const double yaw = kind == "vent_pipe" ? 0.3 * std::sin(a) : a + 0.8;
    // Camera z forward (yaw about world z), x right, y down.
    const Eigen::Matrix3d R_w_level = (Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_w_level *
        Eigen::AngleAxisd(0.15 * std::sin(3 * a), Eigen::Vector3d::UnitX()).toRotationMatrix();
    poses.emplace_back(Eigen::Quaterniond(R), p);
  }
  return poses;
}

void BM_Render(benchmark::State& state, const std::string& kind, int supersample) {
  const auto scene = vinsm::sim::BuildScene(Spec(kind));
  const auto camera = Camera();
  const std::vector<vinsm::Pose3> poses = Poses(kind);
  vinsm::sim::RenderOptions options;
  options.supersample = supersample;
  cv::Mat image, depth;
  scene->Render(*camera, poses[0], options, 0, &image, &depth);  // warm the ray cache
  std::size_t k = 0;
  for (auto _ : state) {
    scene->Render(*camera, poses[k % poses.size()], options, k, &image, &depth);
    benchmark::DoNotOptimize(image.data);
    ++k;
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_Render, box_room, std::string("box_room"), 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Render, corridor, std::string("corridor"), 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Render, hall, std::string("hall"), 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Render, vent_pipe, std::string("vent_pipe"), 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Render, box_room_supersample2, std::string("box_room"), 2)
    ->Unit(benchmark::kMillisecond);

void BM_BuildScene(benchmark::State& state, const std::string& kind) {
  for (auto _ : state) {
    auto scene = vinsm::sim::BuildScene(Spec(kind));
    benchmark::DoNotOptimize(scene.get());
  }
}
BENCHMARK_CAPTURE(BM_BuildScene, box_room, std::string("box_room"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_BuildScene, hall, std::string("hall"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_BuildScene, vent_pipe, std::string("vent_pipe"))
    ->Unit(benchmark::kMillisecond);

void BM_PngEncode(benchmark::State& state) {
  const auto scene = vinsm::sim::BuildScene(Spec("box_room"));
  cv::Mat image;
  scene->Render(*Camera(), Poses("box_room")[3], vinsm::sim::RenderOptions{}, 1, &image, nullptr);
  // range(0) < 0: OpenCV's default compression level.
  std::vector<int> params;
  if (state.range(0) >= 0) params = {cv::IMWRITE_PNG_COMPRESSION, static_cast<int>(state.range(0))};
  std::vector<std::uint8_t> buffer;
  for (auto _ : state) {
    cv::imencode(".png", image, buffer, params);
    benchmark::DoNotOptimize(buffer.data());
  }
  state.counters["bytes"] = static_cast<double>(buffer.size());
}
BENCHMARK(BM_PngEncode)->Arg(1)->Arg(-1)->Unit(benchmark::kMillisecond);

}  // namespace
BENCHMARK_MAIN();
