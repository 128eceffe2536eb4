#include <gtest/gtest.h>

#include "vinsm/core/diagnostics.h"

namespace vinsm {
namespace {

TEST(Diagnostics, CountsPerKindAndCapsMessages) {
  Diagnostics d;
  for (std::size_t i = 0; i < Diagnostics::kMaxMessages + 5; ++i) d.Warn("a", "x");
  d.Warn("b", "file.csv:3: bad");
  EXPECT_EQ(d.Count("a"), Diagnostics::kMaxMessages + 5);
  EXPECT_EQ(d.Count("b"), 1u);
  EXPECT_EQ(d.Count("c"), 0u);
  EXPECT_EQ(d.Total(), Diagnostics::kMaxMessages + 6);
  EXPECT_EQ(d.Messages().size(), Diagnostics::kMaxMessages);
  Diagnostics e;
  e.Warn("b", "y");
  e.Merge(d);
  EXPECT_EQ(e.Count("b"), 2u);
}

}  // namespace
}  // namespace vinsm
