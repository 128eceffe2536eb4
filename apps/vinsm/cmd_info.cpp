#include "commands.h"

namespace vinsm::cli {

void RegisterInfo(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("info", "TODO");
  cmd->callback([exit_code]() { *exit_code = 1; });
}

}  // namespace vinsm::cli
