#include "vinsm/core/diagnostics.h"

namespace vinsm {

void Diagnostics::Warn(const std::string& kind, const std::string& message) {
  if (counts_[kind]++ == 0) first_[kind] = message;
  if (messages_.size() < kMaxMessages) messages_.push_back(kind + ": " + message);
}

const std::string& Diagnostics::FirstMessage(const std::string& kind) const {
  static const std::string kNone;
  const auto it = first_.find(kind);
  return it == first_.end() ? kNone : it->second;
}

std::vector<std::string> Diagnostics::Summary() const {
  std::vector<std::string> lines;
  lines.reserve(counts_.size());
  for (const auto& [kind, count] : counts_) {
    lines.push_back(kind + ": " + std::to_string(count) + (count == 1 ? " warning" : " warnings") +
                    "; the first: " + FirstMessage(kind));
  }
  return lines;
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
  for (const auto& [kind, count] : other.counts_) {
    if (counts_[kind] == 0) first_[kind] = other.FirstMessage(kind);
    counts_[kind] += count;
  }
  for (const auto& m : other.messages_) {
    if (messages_.size() >= kMaxMessages) break;
    messages_.push_back(m);
  }
}

}  // namespace vinsm
