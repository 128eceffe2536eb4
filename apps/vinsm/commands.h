#pragma once

#include <CLI/CLI.hpp>

namespace vinsm::cli {

// Each subcommand lives in its own cmd_<name>.cpp and registers itself on the app. The callback
// stored by a command sets `exit_code` (0 success, 1 runtime failure, 2 usage/config error).
void RegisterEval(CLI::App& app, int* exit_code);
void RegisterInfo(CLI::App& app, int* exit_code);
void RegisterRun(CLI::App& app, int* exit_code);
void RegisterSim(CLI::App& app, int* exit_code);
void RegisterTrack(CLI::App& app, int* exit_code);

}  // namespace vinsm::cli
