#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

namespace vinsm {

/// Collects counted warnings about skipped or repaired input (a listed-but-missing image, a
/// non-monotonic timestamp, a NaN IMU value, ...). Readers report here instead of logging
/// globally, so the caller decides what to print and tests can assert on counts.
/// Not thread-safe: each stage owns its own instance.
class Diagnostics {
 public:
  /// Maximum number of message texts retained; counts are always exact.
  static constexpr std::size_t kMaxMessages = 1000;

  /// Records one warning of category `kind` (a short stable key such as "missing_image") with a
  /// message naming the file and line.
  void Warn(const std::string& kind, const std::string& message);

  /// Number of warnings recorded for `kind` (0 if none).
  std::size_t Count(const std::string& kind) const;
  /// Total number of warnings of all kinds.
  std::size_t Total() const;
  /// Counts per kind, ordered by kind.
  const std::map<std::string, std::size_t>& Counts() const { return counts_; }
  /// The first kMaxMessages messages, each prefixed by its kind.
  const std::vector<std::string>& Messages() const { return messages_; }
  /// The first message recorded for `kind`, without the prefix ("" if none).
  const std::string& FirstMessage(const std::string& kind) const;
  /// One line per kind, ordered by kind: "kind: N warning(s); the first: message". What a
  /// caller prints when a warning repeated on every frame should show once, with its count.
  std::vector<std::string> Summary() const;
  /// Adds all counts and messages of `other` to this.
  void Merge(const Diagnostics& other);

 private:
  std::map<std::string, std::size_t> counts_;
  std::map<std::string, std::string> first_;  // kept apart: messages_ stops at kMaxMessages
  std::vector<std::string> messages_;
};

}  // namespace vinsm
