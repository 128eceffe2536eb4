// Fuzzes estimator.yaml loading from a file (LoadEstimatorConfig). Every input must either be
// rejected with one vinsm::Error naming the file on one line, or give a configuration that
// validates and survives the EstimatorConfigToYaml round trip unchanged.

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "fuzz_util.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const vinsm::fuzz::InputFile file("estimator", ".yaml");
  const std::string& path = file.Write(vinsm::fuzz::AsText(data, size));
  vinsm::EstimatorConfig config;
  try {
    config = vinsm::LoadEstimatorConfig(path);
  } catch (const vinsm::Error& e) {
    const std::string message = e.what();
    FUZZ_CHECK(vinsm::fuzz::NamesSource(message, path), message);
    FUZZ_CHECK(message.find('\n') == std::string::npos, message);
    return 0;
  }
  std::string yaml;
  try {
    vinsm::ValidateEstimatorConfig(config);
    yaml = vinsm::EstimatorConfigToYaml(config);
    const vinsm::EstimatorConfig again = vinsm::ParseEstimatorConfig(yaml, "roundtrip.yaml");
    FUZZ_CHECK(vinsm::EstimatorConfigToYaml(again) == yaml, yaml);
  } catch (const vinsm::Error& e) {
    FUZZ_CHECK(false,
               std::string("accepted config fails its round trip: ") + e.what() + "\n" + yaml);
  }
  std::ostringstream printed;
  vinsm::PrintEstimatorConfig(config, printed);
  return 0;
}
