// Per-call cost of the camera models on the front end's and back end's hot paths.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "vinsm/camera/camera_model.h"

namespace {

vinsm::CameraIntrinsics EurocCam0() {
  vinsm::CameraIntrinsics in;
  in.model = "pinhole-radtan";
  in.width = 752;
  in.height = 480;
  in.fx = 458.654;
  in.fy = 457.296;
  in.cx = 367.215;
  in.cy = 248.375;
  in.distortion = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
  return in;
}

vinsm::CameraIntrinsics TumViCam0() {
  vinsm::CameraIntrinsics in;
  in.model = "equidistant";
  in.width = 512;
  in.height = 512;
  in.fx = 190.97847715128717;
  in.fy = 190.9733070521226;
  in.cx = 254.93170605935475;
  in.cy = 256.8974428996504;
  in.distortion = {0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202,
                   0.00020293673591811182};
  return in;
}

vinsm::CameraIntrinsics Model(int which) { return which == 0 ? EurocCam0() : TumViCam0(); }

// Points whose pixels cover the image, and those pixels.
void MakeSamples(const vinsm::CameraModel& cam, std::vector<Eigen::Vector3d>* points,
                 std::vector<Eigen::Vector2d>* pixels) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, cam.width() - 1.0), v(0.0, cam.height() - 1.0);
  while (points->size() < 1024) {
    const Eigen::Vector2d px(u(rng), v(rng));
    Eigen::Vector3d f;
    if (!cam.Unproject(px, &f)) continue;
    points->push_back(3.0 * f);
    pixels->push_back(px);
  }
}

void BM_ProjectWithJacobian(benchmark::State& state) {
  const auto cam = vinsm::MakeCameraModel(Model(static_cast<int>(state.range(0))));
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakeSamples(*cam, &points, &pixels);
  std::size_t i = 0;
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(cam->Project(points[i++ & 1023], &uv, &J));
    benchmark::DoNotOptimize(J);
  }
  state.SetLabel(cam->intrinsics().model);
}
BENCHMARK(BM_ProjectWithJacobian)->Arg(0)->Arg(1);

void BM_Project(benchmark::State& state) {
  const auto cam = vinsm::MakeCameraModel(Model(static_cast<int>(state.range(0))));
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakeSamples(*cam, &points, &pixels);
  std::size_t i = 0;
  Eigen::Vector2d uv;
  for (auto _ : state) {
    benchmark::DoNotOptimize(cam->Project(points[i++ & 1023], &uv));
    benchmark::DoNotOptimize(uv);
  }
  state.SetLabel(cam->intrinsics().model);
}
BENCHMARK(BM_Project)->Arg(0)->Arg(1);

void BM_Unproject(benchmark::State& state) {
  const auto cam = vinsm::MakeCameraModel(Model(static_cast<int>(state.range(0))));
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakeSamples(*cam, &points, &pixels);
  std::size_t i = 0;
  Eigen::Vector3d f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(cam->Unproject(pixels[i++ & 1023], &f));
    benchmark::DoNotOptimize(f);
  }
  state.SetLabel(cam->intrinsics().model);
}
BENCHMARK(BM_Unproject)->Arg(0)->Arg(1);

// 300 features per frame, as a front end undistorts them.
void BM_UnprojectToNormalizedBatch300(benchmark::State& state) {
  const auto cam = vinsm::MakeCameraModel(Model(static_cast<int>(state.range(0))));
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakeSamples(*cam, &points, &pixels);
  std::vector<cv::Point2f> uv;
  for (int i = 0; i < 300; ++i) {
    uv.emplace_back(static_cast<float>(pixels[i].x()), static_cast<float>(pixels[i].y()));
  }
  std::vector<Eigen::Vector2d> xy;
  std::vector<std::uint8_t> ok;
  for (auto _ : state) {
    cam->UnprojectToNormalizedBatch(uv, &xy, &ok);
    benchmark::DoNotOptimize(xy.data());
  }
  state.SetItemsProcessed(state.iterations() * 300);
  state.SetLabel(cam->intrinsics().model);
}
BENCHMARK(BM_UnprojectToNormalizedBatch300)->Arg(0)->Arg(1);

}  // namespace

BENCHMARK_MAIN();
