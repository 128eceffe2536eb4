// Fuzzes rig.yaml parsing (ParseRigConfig). Every input must either be rejected with one
// vinsm::Error naming the source on one line, or give a rig that validates and survives the
// RigConfigToYaml round trip unchanged (the writer's documented guarantee).

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "fuzz_util.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"

namespace {

constexpr const char* kSource = "fuzz_rig.yaml";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using vinsm::fuzz::AsText;
  using vinsm::fuzz::NamesSource;
  const std::string text(AsText(data, size));
  vinsm::RigConfig rig;
  try {
    rig = vinsm::ParseRigConfig(text, kSource);
  } catch (const vinsm::Error& e) {
    const std::string message = e.what();
    FUZZ_CHECK(NamesSource(message, kSource), message);
    FUZZ_CHECK(message.find('\n') == std::string::npos, message);
    return 0;
  }
  std::string yaml;
  try {
    vinsm::ValidateRigConfig(rig);
    yaml = vinsm::RigConfigToYaml(rig);
    const vinsm::RigConfig again = vinsm::ParseRigConfig(yaml, "roundtrip.yaml");
    FUZZ_CHECK(vinsm::RigConfigToYaml(again) == yaml, yaml);
  } catch (const vinsm::Error& e) {
    FUZZ_CHECK(false, std::string("accepted rig fails its round trip: ") + e.what() + "\n" + yaml);
  }
  std::ostringstream printed;
  vinsm::PrintRigConfig(rig, printed);
  return 0;
}
