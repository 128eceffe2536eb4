#include <iostream>

#include <CLI/CLI.hpp>

#include "commands.h"
#include "vinsm/core/error.h"
#include "vinsm/core/memory.h"

int main(int argc, char** argv) {
  vinsm::TuneAllocatorForLargeBuffers();
  CLI::App app{"vinsm: asynchronous multi-camera + IMU visual-inertial odometry"};
  app.require_subcommand(1);
  int exit_code = 0;
  vinsm::cli::RegisterEval(app, &exit_code);
  vinsm::cli::RegisterInfo(app, &exit_code);
  vinsm::cli::RegisterRun(app, &exit_code);
  vinsm::cli::RegisterSim(app, &exit_code);
  vinsm::cli::RegisterTrack(app, &exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const vinsm::Error& e) {
    std::cerr << "vinsm: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "vinsm: unexpected error: " << e.what() << "\n";
    return 1;
  }
  return exit_code;
}
