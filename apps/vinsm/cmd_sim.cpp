#include "commands.h"

namespace vinsm::cli {

void RegisterSim(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("sim", "TODO");
  cmd->callback([exit_code]() { *exit_code = 1; });
}

}  // namespace vinsm::cli
