#include "problem_builder.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <unordered_map>

#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <Eigen/Eigenvalues>

#include "vinsm/backend/factors/depth_factor.h"
#include "vinsm/backend/factors/reprojection_factor.h"
#include "vinsm/backend/factors/zero_velocity_factor.h"

namespace vinsm::backend {

void FeatureFactors(const Feature& feature, ModuleState& mod, const PoseManifold* pose_manifold,
                    double depth_gate_m, std::vector<FactorSpec>* out) {
  const auto& anchor = feature.obs.front();
  const TimedObservation a = anchor.Left();
  double* rho = const_cast<double*>(feature.rho);
  if (anchor.f.has_right && mod.stereo) {
    out->push_back({std::make_unique<StereoAnchorFactor>(a, anchor.Right(), mod.sqrt_info1),
                    mod.reprojection_loss.get(),
                    {mod.ext0, mod.ext1, rho, mod.td},
                    {pose_manifold, pose_manifold, nullptr, nullptr}});
  }
  if (anchor.f.depth > 0.0 && mod.rgbd &&
      std::abs(1.0 / feature.rho[0] - anchor.f.depth) < depth_gate_m) {
    out->push_back(
        {std::make_unique<DepthAnchorFactor>(anchor.f.depth, mod.calib.depth.noise_sigma_m),
         mod.depth_loss.get(),
         {rho},
         {nullptr}});
  }
  double* pose_i = anchor.frame->pose;
  for (std::size_t k = 1; k < feature.obs.size(); ++k) {
    const auto& o = feature.obs[k];
    double* pose_j = o.frame->pose;
    out->push_back({std::make_unique<ReprojectionFactor>(a, o.Left(), mod.sqrt_info0),
                    mod.reprojection_loss.get(),
                    {pose_i, pose_j, mod.ext0, rho, mod.td},
                    {pose_manifold, pose_manifold, pose_manifold, nullptr, nullptr}});
    if (o.f.has_right && mod.stereo) {
      out->push_back(
          {std::make_unique<StereoReprojectionFactor>(a, o.Right(), mod.sqrt_info1),
           mod.reprojection_loss.get(),
           {pose_i, pose_j, mod.ext0, mod.ext1, rho, mod.td},
           {pose_manifold, pose_manifold, pose_manifold, pose_manifold, nullptr, nullptr}});
    }
    if (o.f.depth > 0.0 && mod.rgbd) {
      PointTransfer t;
      TransferPoint(pose_i, pose_j, mod.ext0, mod.ext0, feature.rho[0], mod.td[0], a, false, &t);
      if (std::abs(t.p_target.z() - o.f.depth) < depth_gate_m) {
        out->push_back({std::make_unique<DepthFactor>(a, o.f.depth, mod.calib.depth.noise_sigma_m),
                        mod.depth_loss.get(),
                        {pose_i, pose_j, mod.ext0, rho, mod.td},
                        {pose_manifold, pose_manifold, pose_manifold, nullptr, nullptr}});
      }
    }
  }
}

void AddRestFactors(const EstimatorState& s, Frame* frame, Frame* next,
                    std::vector<FactorSpec>* out) {
  const BackendOptions& b = s.config.backend;
  if (!b.zupt || !frame->at_rest) return;
  out->push_back({std::make_unique<ZeroVelocityFactor>(b.zupt_velocity_sigma),
                  nullptr,
                  {frame->speed_bias},
                  {nullptr}});
  if (next && next->at_rest && next->rest_period == frame->rest_period) {
    out->push_back({std::make_unique<NoMotionFactor>(b.zupt_position_sigma, b.zupt_rotation_sigma),
                    nullptr,
                    {frame->pose, next->pose},
                    {&s.pose_manifold, &s.pose_manifold}});
  }
}

void ProblemBuilder::Solve() {
  std::vector<FactorSpec> specs;
  for (std::size_t i = 0; i + 1 < s_.window.size(); ++i) {
    Frame& a = *s_.window[i];
    Frame& b = *s_.window[i + 1];
    if (a.to_next->SumDt() > s_.config.backend.max_imu_interval_s) continue;
    specs.push_back({std::make_unique<ImuFactor>(*a.to_next),
                     nullptr,
                     {a.pose, a.speed_bias, b.pose, b.speed_bias},
                     {}});
  }
  for (std::size_t i = 0; i < s_.window.size(); ++i) {
    AddRestFactors(s_, s_.window[i].get(),
                   i + 1 < s_.window.size() ? s_.window[i + 1].get() : nullptr, &specs);
  }
  s_.last_active_features = 0;
  for (auto& [key, feature] : s_.features) {
    feature.active = feature.has_depth &&
                     static_cast<int>(feature.obs.size()) >= s_.config.backend.min_observations;
    if (!feature.active) continue;
    ++s_.last_active_features;
    FeatureFactors(feature, *s_.modules[feature.module], &s_.pose_manifold,
                   s_.config.backend.depth_gate_m, &specs);
  }
  // Both solvers take the same blocks, factors, constant blocks and bounds: Ceres (the
  // reference) or the structured solver, which eliminates the inverse depths per landmark and
  // takes the prior in information form.
  const bool structured = s_.config.backend.solver == "structured";
  if (s_.prior && !structured) {
    specs.push_back({std::make_unique<MarginalizationFactor>(s_.prior),
                     nullptr,
                     s_.prior->KeptAddresses(),
                     {}});
  }

  // The solve runs on a copy of the states in one contiguous buffer, laid out in a fixed order
  // (frames in window order, then modules, then inverse depths in feature order). Ceres orders
  // the blocks of an elimination group by address; with heap addresses that order, and so the
  // rounding of the result, would change from process to process.
  struct Slot {
    double* state;
    int size;
    bool pose;
  };
  std::vector<Slot> slots;
  for (const auto& f : s_.window) {
    slots.push_back({f->pose, 7, true});
    slots.push_back({f->speed_bias, 9, false});
  }
  for (const auto& mod : s_.modules) {
    slots.push_back({mod->ext0, 7, true});
    if (mod->stereo) slots.push_back({mod->ext1, 7, true});
    slots.push_back({mod->td, 1, false});
  }
  const std::size_t first_depth = slots.size();
  for (auto& [key, feature] : s_.features) {
    if (feature.active) slots.push_back({feature.rho, 1, false});
  }
  std::size_t total = 0;
  for (const Slot& slot : slots) total += static_cast<std::size_t>(slot.size);
  std::vector<double> arena(total);
  std::unordered_map<const double*, double*> in_arena;
  std::size_t offset = 0;
  for (const Slot& slot : slots) {
    std::copy(slot.state, slot.state + slot.size, arena.data() + offset);
    in_arena.emplace(slot.state, arena.data() + offset);
    offset += static_cast<std::size_t>(slot.size);
  }

  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  std::optional<ceres::Problem> problem;
  ceres::Solver::Options options;
  if (structured) {
    structured_.Clear();
  } else {
    problem.emplace(problem_options);
    options.linear_solver_ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  }
  for (std::size_t k = 0; k < slots.size(); ++k) {
    double* block = in_arena.at(slots[k].state);
    const bool landmark = k >= first_depth;
    const ceres::Manifold* manifold = slots[k].pose ? &s_.pose_manifold : nullptr;
    if (structured) {
      structured_.AddParameterBlock(block, slots[k].size, manifold, landmark);
    } else {
      problem->AddParameterBlock(block, slots[k].size, slots[k].pose ? &s_.pose_manifold : nullptr);
      options.linear_solver_ordering->AddElementToGroup(block, landmark ? 0 : 1);
    }
  }
  for (FactorSpec& spec : specs) {
    for (double*& block : spec.blocks) block = in_arena.at(block);
    if (structured) {
      structured_.AddResidualBlock(spec.cost.get(), spec.loss, spec.blocks);
    } else {
      problem->AddResidualBlock(spec.cost.get(), const_cast<ceres::LossFunction*>(spec.loss),
                                spec.blocks);
    }
  }
  if (s_.prior && structured) {
    std::vector<double*> prior_blocks = s_.prior->KeptAddresses();
    for (double*& block : prior_blocks) block = in_arena.at(block);
    structured_.AddPrior(s_.prior.get(), prior_blocks);
  }
  const auto set_constant = [&](double* block) {
    if (structured) {
      structured_.SetParameterBlockConstant(block);
    } else {
      problem->SetParameterBlockConstant(block);
    }
  };
  const double second_axis_rate =
      s_.config.backend.estimate_extrinsic ? SecondAxisRotationRateDegS() : 0.0;
  for (std::size_t i = 0; i < s_.modules.size(); ++i) {
    const ModuleState& mod = *s_.modules[i];
    const int module = static_cast<int>(i);
    const bool ext_free =
        s_.config.backend.estimate_extrinsic && ExtrinsicExcited(module, second_axis_rate);
    const bool td_free = s_.config.backend.estimate_td && TimeOffsetExcited(module);
    for (const double* ext : {mod.ext0, mod.ext1}) {
      const auto it = in_arena.find(ext);
      if (it == in_arena.end()) continue;  // every slot is a parameter block of the problem
      if (ext_free) {
        ++s_.stats.modules[i].solves_extrinsic_free;
      } else {
        set_constant(it->second);
      }
    }
    double* td = in_arena.at(mod.td);
    if (td_free) {
      ++s_.stats.modules[i].solves_td_free;
      const double bound = s_.config.backend.td_max_offset_s;
      if (structured) {
        structured_.SetParameterBounds(td, 0, mod.calib.t_d - bound, mod.calib.t_d + bound);
      } else {
        problem->SetParameterLowerBound(td, 0, mod.calib.t_d - bound);
        problem->SetParameterUpperBound(td, 0, mod.calib.t_d + bound);
      }
    } else {
      set_constant(td);
    }
  }

  const Pose3 oldest_before = ReadPoseBlock(s_.window.front()->pose);
  if (structured) {
    StructuredSolverOptions structured_options;
    structured_options.max_iterations = s_.config.backend.max_solver_iterations;
    if (!s_.config.sequential) structured_options.max_time_s = s_.config.backend.max_solver_time_s;
    const StructuredSolverSummary summary = structured_.Solve(structured_options);
    s_.last_solve_failed = !summary.usable;
    s_.stats.ceres_ms.Add(summary.total_time_s * 1e3);
    s_.stats.solver_iterations.Add(summary.iterations);
  } else {
    options.linear_solver_type = ceres::DENSE_SCHUR;
    options.trust_region_strategy_type = ceres::DOGLEG;
    options.max_num_iterations = s_.config.backend.max_solver_iterations;
    // A wall-clock budget makes the result depend on machine load: the deterministic
    // (sequential) mode bounds the solve by iterations only.
    if (!s_.config.sequential) {
      options.max_solver_time_in_seconds = s_.config.backend.max_solver_time_s;
    }
    options.num_threads = s_.config.backend.num_threads;
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &*problem, &summary);
    s_.last_solve_failed = !summary.IsSolutionUsable();
    s_.stats.ceres_ms.Add(summary.total_time_in_seconds * 1e3);
    // Ceres records the initial evaluation as iteration 0; the others are the steps.
    s_.stats.solver_iterations.Add(
        summary.iterations.empty() ? 0 : static_cast<int>(summary.iterations.size()) - 1);
  }
  for (const Slot& slot : slots) {
    const double* solved = in_arena.at(slot.state);
    std::copy(solved, solved + slot.size, slot.state);
  }
  RestoreGauge(oldest_before);
}

// RMS angular rate over the window about its second principal rotation axis (from the
// gyro, bias-corrected): near zero for yaw-only motion, which leaves the extrinsic
// unobservable along the yaw axis (Yang and Shen, "Monocular visual-inertial state estimation
// with online initialization and camera-IMU extrinsic calibration", 2017).
double ProblemBuilder::SecondAxisRotationRateDegS() const {
  if (s_.window.size() < 2) return 0.0;
  const Eigen::Map<const Eigen::Vector3d> bg(s_.window.back()->speed_bias + 6);
  Eigen::Matrix3d second_moment = Eigen::Matrix3d::Zero();
  int n = 0;
  for (auto it = std::lower_bound(s_.imu.begin(), s_.imu.end(), s_.window.front()->t_ns,
                                  [](const ImuSample&s, std::int64_t t) { return s.t_ns < t; });
       it != s_.imu.end() && it->t_ns <= s_.window.back()->t_ns; ++it, ++n) {
    const Eigen::Vector3d w = it->gyro - bg;
    second_moment += w * w.transpose();
  }
  if (n == 0) return 0.0;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(second_moment / n);
  return std::sqrt(std::max(eig.eigenvalues()(1), 0.0)) * 180.0 / M_PI;
}

bool ProblemBuilder::ExtrinsicExcited(int module, double second_axis_rate) const {
  if (second_axis_rate < s_.config.backend.calib_min_rotation_rate_deg_s) return false;
  int long_tracks = 0;
  for (const auto& [key, feature] : s_.features) {
    if (feature.module == module && feature.active &&
        static_cast<int>(feature.obs.size()) >= s_.config.backend.calib_min_track_length) {
      ++long_tracks;
    }
  }
  return long_tracks >= s_.config.backend.calib_min_long_tracks;
}

// t_d moves an observation by velocity * t_d (eq. 1), so it is observable only while the
// image moves: the median speed of the module's tracked features (new ones have no velocity
// yet) over the window must reach the gate. Observations attached to another camera's state
// count too: they are compensated by t_d in the same way.
bool ProblemBuilder::TimeOffsetExcited(int module) const {
  std::vector<double> speeds;
  for (const auto& [key, feature] : s_.features) {
    if (feature.module != module) continue;
    for (const Observation& o : feature.obs) {
      if (!o.f.velocity.isZero()) {
        speeds.push_back(o.f.velocity.norm());
      }
    }
  }
  if (speeds.empty()) return false;
  const auto mid = speeds.begin() + static_cast<std::ptrdiff_t>(speeds.size() / 2);
  std::nth_element(speeds.begin(), mid, speeds.end());
  return *mid * s_.modules[module]->focal0 >= s_.config.backend.td_min_feature_speed_px_s;
}

void ProblemBuilder::RestoreGauge(const Pose3& oldest_before) {
  // Position and yaw are unobservable in VIO (the cost is invariant to them), so the solver
  // may move the whole window along them: weak, numerically noisy prior directions are then
  // the only thing deciding where it goes. Undo that motion (as VINS-Mono does after each
  // solve) so consecutive outputs share one world frame: a rotation about gravity and a
  // translation that put the oldest frame back where it was.
  const Pose3 oldest_after = ReadPoseBlock(s_.window.front()->pose);
  const Eigen::Vector3d x_before = oldest_before.q * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x_after = oldest_after.q * Eigen::Vector3d::UnitX();
  const double yaw = std::atan2(x_before.y(), x_before.x()) - std::atan2(x_after.y(), x_after.x());
  const Eigen::Quaterniond R(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  for (const auto& f : s_.window) {
    ImuState s = f->State();
    s.p = R * (s.p - oldest_after.p) + oldest_before.p;
    s.q = (R * s.q).normalized();
    s.v = R * s.v;
    f->SetState(s);
  }
}

}  // namespace vinsm::backend
