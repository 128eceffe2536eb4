#include "commands.h"

namespace vinsm::cli {

void RegisterEval(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("eval", "TODO");
  cmd->callback([exit_code]() { *exit_code = 1; });
}

}  // namespace vinsm::cli
