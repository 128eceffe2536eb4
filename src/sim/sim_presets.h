#pragma once

#include <cstddef>

namespace vinsm::sim::internal {

/// A built-in scenario: the text of config/scenarios/<name>.yaml, embedded at build time by
/// src/sim/embed_presets.cmake (so presets work from the build tree and after install).
struct EmbeddedPreset {
  const char* name;
  const char* text;
};

extern const EmbeddedPreset kEmbeddedPresets[];
extern const std::size_t kNumEmbeddedPresets;

}  // namespace vinsm::sim::internal
