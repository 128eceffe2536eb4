#include <iostream>
#include <new>
#include <string>

#include <CLI/CLI.hpp>

#include "commands.h"
#include "solver_log.h"
#include "vinsm/core/error.h"
#include "vinsm/core/memory.h"

namespace {

// Messages of some libraries (OpenCV's cv::Exception) span lines; an error is printed as one.
std::string OneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

}  // namespace

int main(int argc, char** argv) {
  vinsm::TuneAllocatorForLargeBuffers();
  vinsm::cli::InitSolverLogging(argv[0]);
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
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "vinsm: error: " << OneLine(e.what()) << " (see --help)\n";
    return 2;
  } catch (const vinsm::Error& e) {
    std::cerr << "vinsm: error: " << OneLine(e.what()) << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "vinsm: error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    // A library's exception (OpenCV, Ceres, yaml-cpp, std): an internal problem, not bad input.
    std::cerr << "vinsm: error: internal: " << OneLine(e.what()) << "\n";
    return 1;
  }
  return exit_code;
}
