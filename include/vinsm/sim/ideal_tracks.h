#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm::sim {

/// Options of the ideal-tracks writer (docs/TRACKS.md, "Ideal tracks from the simulator").
struct IdealTracksOptions {
  double pixel_noise_px = 0.5;  ///< Gaussian noise (sigma, pixels) on every projected pixel
  /// Features per frame and module; 0: the scenario's coordinator.total_features split evenly.
  int features_per_frame = 0;
  int num_landmarks = 20000;  ///< scene surface points, cast from the flight in random directions
  /// Minimum pixel distance between a new feature and the kept ones; < 0: the scenario's
  /// frontend.min_distance_px.
  double min_distance_px = -1.0;
};

struct IdealTracksReport {
  std::vector<std::string> module_ids;
  std::vector<int> frames;            ///< frames written per module (covered ones empty)
  std::vector<double> mean_features;  ///< per module, over its frames
  std::size_t landmarks = 0;          ///< scene points the tracks were drawn from
};

/// Writes the tracks an ideal front end would produce for `scenario` (with `options` applied as
/// in RunSimulation: seed, duration, motion) to the tracks file `path`: the same frame slots and
/// stamps as the rendered dataset (drops, unplugged and covered periods alike; a covered frame
/// has no features and ends every track), each frame observing landmarks on the scene's
/// surfaces at the true exposure pose of the true rig. A module keeps the landmarks it tracked
/// while they stay in view and unoccluded and adds new ones, at least min_distance_px from the
/// kept ones, up to its feature count. Pixels get Gaussian noise and are unprojected to the
/// normalized plane; stereo modules add the right camera's observation when it sees the point,
/// RGB-D modules the depth (camera z with the module's z^2 noise, within its range).
/// Deterministic in the seed; no image is rendered. Throws vinsm::Error as RunSimulation.
IdealTracksReport WriteIdealTracks(Scenario scenario, const SimOptions& options,
                                   const IdealTracksOptions& tracks, const std::string& path);

}  // namespace vinsm::sim
