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

// A warning repeated past kMaxMessages still has its first text, once per kind, in Summary();
// Merge keeps the earlier first message of a kind both sides have.
TEST(Diagnostics, SummaryHasOneLinePerKindWithCountAndFirstMessage) {
  Diagnostics d;
  for (std::size_t i = 0; i < Diagnostics::kMaxMessages; ++i) d.Warn("a", "a" + std::to_string(i));
  d.Warn("b", "b first");
  d.Warn("b", "b second");
  EXPECT_EQ(d.FirstMessage("a"), "a0");
  EXPECT_EQ(d.FirstMessage("b"), "b first");  // not among Messages(): the cap was reached
  EXPECT_EQ(d.FirstMessage("c"), "");
  const std::vector<std::string> lines = d.Summary();
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0],
            "a: " + std::to_string(Diagnostics::kMaxMessages) + " warnings; the first: a0");
  EXPECT_EQ(lines[1], "b: 2 warnings; the first: b first");
  Diagnostics e;
  e.Warn("b", "e's b");
  e.Merge(d);
  EXPECT_EQ(e.FirstMessage("b"), "e's b");
  EXPECT_EQ(e.FirstMessage("a"), "a0");
  EXPECT_EQ(e.Summary()[1], "b: 3 warnings; the first: e's b");
  Diagnostics one;
  one.Warn("c", "only");
  EXPECT_EQ(one.Summary(), std::vector<std::string>{"c: 1 warning; the first: only"});
}

}  // namespace
}  // namespace vinsm
