// Micro-benchmarks of the IMU back-end brick: preintegrating one frame interval of 10 samples
// (200 Hz IMU, 20 Hz camera) and evaluating the Ceres IMU factor with all Jacobians.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <vector>

#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/imu_factor.h"
#include "vinsm/imu/preintegration.h"

namespace {

using vinsm::ImuSample;

// A gently rotating and accelerating body sampled at 200 Hz.
std::vector<ImuSample> MakeSamples(int count) {
  std::vector<ImuSample> samples;
  for (int k = 0; k < count; ++k) {
    const double t = 0.005 * k;
    ImuSample s;
    s.t_ns = vinsm::SecToNs(t);
    s.accel = Eigen::Vector3d(0.3 * std::sin(2.0 * t), 0.2 * std::cos(1.5 * t), 9.81);
    s.gyro = Eigen::Vector3d(0.1 * std::cos(t), -0.2 * std::sin(1.3 * t), 0.3);
    samples.push_back(s);
  }
  return samples;
}

vinsm::ImuNoise Noise() { return vinsm::ImuNoise::FromCalib(vinsm::ImuCalib{}, 1.0); }

void BM_Preintegrate10Samples(benchmark::State& state) {
  const std::vector<ImuSample> samples = MakeSamples(12);
  const Eigen::Vector3d ba(0.01, 0.02, -0.01);
  const Eigen::Vector3d bg(0.001, -0.002, 0.001);
  // Frame times off the IMU grid: 9 inner samples + 2 interpolated boundaries = 10 steps.
  const std::int64_t t_i = samples[0].t_ns + 1'000'000;
  const std::int64_t t_j = samples[10].t_ns + 1'000'000;
  for (auto _ : state) {
    vinsm::Preintegration pre =
        vinsm::Preintegration::FromSamples(samples, t_i, t_j, ba, bg, Noise());
    benchmark::DoNotOptimize(pre.Covariance().data());
  }
}
BENCHMARK(BM_Preintegrate10Samples);

void BM_Repropagate10Samples(benchmark::State& state) {
  const std::vector<ImuSample> samples = MakeSamples(11);
  vinsm::Preintegration pre =
      vinsm::Preintegration::FromSamples(samples, samples.front().t_ns, samples.back().t_ns,
                                         Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Noise());
  double b = 0.0;
  for (auto _ : state) {
    b += 1e-6;
    pre.Repropagate(Eigen::Vector3d::Constant(b), Eigen::Vector3d::Constant(-b));
    benchmark::DoNotOptimize(pre.Covariance().data());
  }
}
BENCHMARK(BM_Repropagate10Samples);

void BM_ImuFactorEvaluateWithJacobians(benchmark::State& state) {
  const std::vector<ImuSample> samples = MakeSamples(11);
  const vinsm::Preintegration pre =
      vinsm::Preintegration::FromSamples(samples, samples.front().t_ns, samples.back().t_ns,
                                         Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Noise());
  const vinsm::ImuFactor factor(pre);
  vinsm::ImuState si;
  si.q = vinsm::ExpSO3(Eigen::Vector3d(0.1, -0.2, 0.3));
  si.v = Eigen::Vector3d(0.5, 0.1, 0.0);
  vinsm::ImuState sj = pre.Predict(si);
  sj.p += Eigen::Vector3d(0.01, -0.02, 0.005);
  sj.bg += Eigen::Vector3d(0.001, 0.0, 0.0);
  std::array<double, 7> pose_i{si.p.x(), si.p.y(), si.p.z(), si.q.x(),
                               si.q.y(), si.q.z(), si.q.w()};
  std::array<double, 7> pose_j{sj.p.x(), sj.p.y(), sj.p.z(), sj.q.x(),
                               sj.q.y(), sj.q.z(), sj.q.w()};
  std::array<double, 9> sb_i{si.v.x(), si.v.y(), si.v.z(), 0, 0, 0, 0, 0, 0};
  std::array<double, 9> sb_j{sj.v.x(), sj.v.y(), sj.v.z(), 0, 0, 0, sj.bg.x(), 0, 0};
  const double* params[4] = {pose_i.data(), sb_i.data(), pose_j.data(), sb_j.data()};
  std::array<double, 15> residual{};
  std::array<double, 15 * 7> j0{};
  std::array<double, 15 * 9> j1{};
  std::array<double, 15 * 7> j2{};
  std::array<double, 15 * 9> j3{};
  double* jacobians[4] = {j0.data(), j1.data(), j2.data(), j3.data()};
  for (auto _ : state) {
    factor.Evaluate(params, residual.data(), jacobians);
    benchmark::DoNotOptimize(residual.data());
    benchmark::DoNotOptimize(j3.data());
  }
}
BENCHMARK(BM_ImuFactorEvaluateWithJacobians);

void BM_ImuFactorEvaluateResidualOnly(benchmark::State& state) {
  const std::vector<ImuSample> samples = MakeSamples(11);
  const vinsm::Preintegration pre =
      vinsm::Preintegration::FromSamples(samples, samples.front().t_ns, samples.back().t_ns,
                                         Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Noise());
  const vinsm::ImuFactor factor(pre);
  std::array<double, 7> pose_i{0, 0, 0, 0, 0, 0, 1};
  std::array<double, 7> pose_j{0.1, 0, 0, 0, 0, 0.0998, 0.995};
  std::array<double, 9> sb{};
  const double* params[4] = {pose_i.data(), sb.data(), pose_j.data(), sb.data()};
  std::array<double, 15> residual{};
  for (auto _ : state) {
    factor.Evaluate(params, residual.data(), nullptr);
    benchmark::DoNotOptimize(residual.data());
  }
}
BENCHMARK(BM_ImuFactorEvaluateResidualOnly);

}  // namespace

BENCHMARK_MAIN();
