#include "vinsm/core/diagnostics.h"

namespace vinsm {

void Diagnostics::Warn(const std::string& kind, const std::string& message) {
  ++counts_[kind];
  if (messages_.size() < kMaxMessages) messages_.push_back(kind + ": " + message);
}

std::size_t Diagnostics::Count(const std::string& kind) const {
  const auto it = counts_.find(kind);
  return it == counts_.end() ? 0 : it->second;
}

std::size_t Diagnostics::Total() const {
  std::size_t total = 0;
  for (const auto& [kind, count] : counts_) total += count;
  return total;
}

void Diagnostics::Merge(const Diagnostics& other) {
  for (const auto& [kind, count] : other.counts_) counts_[kind] += count;
  for (const auto& m : other.messages_) {
    if (messages_.size() >= kMaxMessages) break;
    messages_.push_back(m);
  }
}

}  // namespace vinsm
