#include "marginalizer.h"

#include <chrono>
#include <optional>

#include <spdlog/spdlog.h>

#include "problem_builder.h"
#include "vinsm/core/error.h"

namespace vinsm::backend {

void Marginalizer::SlideWindow(int module, Frame* newest) {
  if (static_cast<int>(s_.window.size()) <= s_.config.backend.window_size) return;
  Frame* last = nullptr;
  for (const auto& f : s_.window) {
    if (f.get() != newest && f->module == module) last = f.get();
  }
  const auto start = std::chrono::steady_clock::now();
  if (!last || last == s_.window.front().get() || sliding_.IsKeyframe(*last)) {
    MarginalizeOldest();
  } else {
    DropFrame(last);
  }
  s_.stats.marginalization_ms.Add(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
}

void Marginalizer::MarginalizeOldest() {
  Frame* oldest = s_.window.front().get();
  s_.prior = OldestFramePrior();
  ++s_.stats.modules[oldest->module].frames_marginalized;
  sliding_.RemoveObservationsOf(oldest, true);
  s_.window.erase(s_.window.begin());
}

std::shared_ptr<const MarginalizationPrior> Marginalizer::OldestFramePrior() const {
  Frame* oldest = s_.window.front().get();
  Frame* next = s_.window[1].get();
  std::vector<FactorSpec> specs;
  std::vector<const double*> marginalize = {oldest->pose, oldest->speed_bias};
  const MarginalizationOptions options = PriorOptions(s_.config);
  if (s_.prior && options.square_root) {
    specs.push_back({std::make_unique<MarginalizationFactor>(s_.prior), nullptr, {}, {}});
  }
  if (oldest->to_next->SumDt() <= s_.config.backend.max_imu_interval_s) {
    specs.push_back({std::make_unique<ImuFactor>(*oldest->to_next),
                     nullptr,
                     {oldest->pose, oldest->speed_bias, next->pose, next->speed_bias},
                     {&s_.pose_manifold, nullptr, &s_.pose_manifold, nullptr}});
  }
  AddRestFactors(s_, oldest, next, &specs);
  for (const auto& key : oldest->keys) {
    const auto it = s_.features.find(key);
    if (it == s_.features.end()) continue;
    const Feature& feature = it->second;
    if (!feature.active || !feature.has_depth || feature.obs.front().frame != oldest) continue;
    const std::size_t before = specs.size();
    FeatureFactors(feature, *s_.modules[feature.module], &s_.pose_manifold,
                   s_.config.backend.depth_gate_m, &specs);
    // A landmark that lost its other observations since the last solve (a dropped frame) has
    // no factor left: the Schur complement needs every marginalized block constrained.
    if (specs.size() > before) marginalize.push_back(feature.rho);
  }
  std::vector<MarginalizationResidual> residuals;
  if (s_.prior && !options.square_root) {
    residuals.push_back(MarginalizationFactor::InformationResidual(*s_.prior));
  }
  for (FactorSpec& s : specs) {
    if (auto* prior_factor = dynamic_cast<MarginalizationFactor*>(s.cost.get())) {
      residuals.push_back(prior_factor->AsResidual());
    } else {
      residuals.push_back({s.cost.get(), s.loss, s.blocks, s.manifolds});
    }
  }
  try {
    return MarginalizationPrior::Build(residuals, marginalize, options);
  } catch (const Error& e) {
    spdlog::warn("marginalization failed ({}); continuing without a prior", e.what());
    return nullptr;
  }
}

void Marginalizer::DropFrame(Frame* frame) {
  if (s_.prior) {
    std::vector<const double*> marginalize;
    for (const auto& b : s_.prior->kept_blocks()) {
      if (b.address == frame->pose || b.address == frame->speed_bias)
        marginalize.push_back(b.address);
    }
    if (!marginalize.empty()) {
      // The frame is already part of the prior: Schur-complement it out of the prior rather
      // than deleting information the prior holds about its neighbours.
      const MarginalizationOptions options = PriorOptions(s_.config);
      std::optional<MarginalizationFactor> factor;
      if (options.square_root) factor.emplace(s_.prior);
      const MarginalizationResidual input =
          factor ? factor->AsResidual() : MarginalizationFactor::InformationResidual(*s_.prior);
      const bool everything = marginalize.size() == s_.prior->kept_blocks().size();
      try {
        s_.prior =
            everything ? nullptr : MarginalizationPrior::Build({input}, marginalize, options);
      } catch (const Error& e) {
        spdlog::warn("marginalizing a dropped frame out of the prior failed ({})", e.what());
        s_.prior.reset();
      }
    }
  }
  ++s_.stats.modules[frame->module].frames_discarded;
  sliding_.RemoveObservationsOf(frame, true);
  const int i = sliding_.FrameIndex(frame);
  s_.window.erase(s_.window.begin() + i);
  sliding_.EnsureImuIntervals();
}

}  // namespace vinsm::backend
