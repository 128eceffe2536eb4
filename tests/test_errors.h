#pragma once

#include <functional>
#include <string>

#include "vinsm/core/error.h"

namespace vinsm::testing {

/// The message of the vinsm::Error that `f` throws, or "<no vinsm::Error>" when it throws none,
/// so a test can assert both that it failed and what the message names.
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "<no vinsm::Error>";
}

}  // namespace vinsm::testing
