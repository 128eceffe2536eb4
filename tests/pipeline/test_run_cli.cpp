// `vinsm run` as a user calls it: output files, summary keys, camera subsets, frames.csv,
// console output (--quiet, --verbose, terminal or not) and one-line errors.
#include <sys/wait.h>
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {
namespace {

const std::string kVinsm = std::string(VINSM_BINARY_DIR) + "/bin/vinsm";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int RunVinsm(const std::string& args, const std::string& log) {
  const int status = std::system((kVinsm + " " + args + " > " + log + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct Output {
  int code = -1;
  std::string out;
  std::string err;
};

// stdout and stderr apart, both redirected to files (so stderr is not a terminal).
Output RunVinsmSplit(const std::string& args, const std::string& prefix) {
  const int status =
      std::system((kVinsm + " " + args + " > " + prefix + ".out 2> " + prefix + ".err").c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ReadFile(prefix + ".out"),
          ReadFile(prefix + ".err")};
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line)) out.push_back(line);
  return out;
}

bool StartsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

struct FrameRow {
  std::string module;
  int budget = 0;
  std::string decision;
};

// frames.csv: "t_s,module,budget,tracked,features,decision" after a header line.
std::vector<FrameRow> ReadFrames(const std::string& path) {
  std::vector<FrameRow> rows;
  const std::vector<std::string> lines = Lines(ReadFile(path));
  EXPECT_FALSE(lines.empty()) << path;
  if (lines.empty()) return rows;
  EXPECT_EQ(lines[0], "# t_s,module,budget,tracked,features,decision");
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> f;
    std::stringstream ss(lines[i]);
    std::string item;
    while (std::getline(ss, item, ',')) f.push_back(item);
    EXPECT_EQ(f.size(), 6u) << lines[i];
    if (f.size() != 6) continue;
    rows.push_back({f[1], std::stoi(f[2]), f[5]});
  }
  return rows;
}

// The integer after `"key": ` following `"module"` in summary.json.
int CameraCount(const std::string& summary, const std::string& module, const std::string& key) {
  const std::size_t at = summary.find("\"" + module + "\": {");
  const std::size_t k = summary.find("\"" + key + "\": ", at);
  if (at == std::string::npos || k == std::string::npos) return -1;
  return std::stoi(summary.substr(k + key.size() + 4));
}

class RunCli : public ::testing::Test {
 protected:
  // One simulated dataset for the suite: 8 s of the demo (rest, take-off, the first turn).
  static void SetUpTestSuite() {
    Dir() = testing::MakeTempDir("run_cli");
    ASSERT_EQ(RunVinsm("sim --scenario demo --duration 8 --overwrite --out " + Dir() + "/data",
                       Dir() + "/sim.log"),
              0)
        << ReadFile(Dir() + "/sim.log");
  }
  static std::string& Dir() {
    static std::string dir;
    return dir;
  }
};

TEST_F(RunCli, WritesTrajectoryStatesAndSummary) {
  const std::string out = Dir() + "/all";
  ASSERT_EQ(RunVinsm("run --quiet --dataset " + Dir() + "/data --out " + out, out + ".log"), 0)
      << ReadFile(out + ".log");
  Diagnostics diag;
  const Trajectory trajectory =
      ReadTrajectory(out + "/trajectory.tum", TrajectoryFormat::kTum, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ASSERT_GT(trajectory.size(), 100u);
  const std::string summary = ReadFile(out + "/summary.json");
  for (const char* key : {"\"initializations\": 1", "\"resets\": 0", "\"cameras\"", "\"front\"",
                          "\"top\"", "\"down\"", "\"frames_received\"", "\"frames_forwarded\"",
                          "\"frames_dropped\"", "\"frames_marginalized\"", "\"mean_features\"",
                          "\"solver_ms\"", "\"mean\"", "\"p95\"", "\"max\""}) {
    EXPECT_NE(summary.find(key), std::string::npos) << key << " missing in\n" << summary;
  }
  // Per-stage timing (docs/BENCHMARKS.md): the front end's count is its camera's frames.
  for (const char* key :
       {"\"timing\"", "\"coordinator_ms\"", "\"marginalization_ms\"", "\"ceres_ms\"",
        "\"solver_iterations\"", "\"real_time_factor\"", "\"cpu_use\"", "\"peak_rss_mb\""}) {
    EXPECT_NE(summary.find(key), std::string::npos) << key << " missing in\n" << summary;
  }
  const std::size_t fe = summary.find("\"frontend_ms\"", summary.find("\"front\""));
  ASSERT_NE(fe, std::string::npos) << summary;
  EXPECT_EQ(CameraCount(summary.substr(fe), "frontend_ms", "count"),
            CameraCount(summary, "front", "frames_received"));
  // One states.csv row per trajectory row, plus the header.
  const std::string states = ReadFile(out + "/states.csv");
  EXPECT_EQ(static_cast<std::size_t>(std::count(states.begin(), states.end(), '\n')),
            trajectory.size() + 1);
}

// Sequential mode is deterministic across processes too (heap addresses differ between them).
TEST_F(RunCli, TwoRunsWriteIdenticalFiles) {
  std::string trajectory[2], states[2];
  for (int k = 0; k < 2; ++k) {
    const std::string out = Dir() + "/repeat" + std::to_string(k);
    ASSERT_EQ(RunVinsm("run --quiet --dataset " + Dir() + "/data --out " + out, out + ".log"), 0)
        << ReadFile(out + ".log");
    trajectory[k] = ReadFile(out + "/trajectory.tum");
    states[k] = ReadFile(out + "/states.csv");
  }
  EXPECT_FALSE(trajectory[0].empty());
  EXPECT_TRUE(trajectory[0] == trajectory[1]);
  EXPECT_TRUE(states[0] == states[1]);
}

TEST_F(RunCli, CamerasSelectsModulesByIdOrIndex) {
  for (const std::string& cameras : {std::string("top,down"), std::string("1,2")}) {
    const std::string out = Dir() + "/sub_" + cameras;
    ASSERT_EQ(
        RunVinsm("run --quiet --cameras " + cameras + " --dataset " + Dir() + "/data --out " + out,
                 out + ".log"),
        0)
        << ReadFile(out + ".log");
    const std::string summary = ReadFile(out + "/summary.json");
    EXPECT_EQ(summary.find("\"front\""), std::string::npos) << summary;
    EXPECT_NE(summary.find("\"top\""), std::string::npos);
    EXPECT_NE(summary.find("\"down\""), std::string::npos);
  }
}

TEST_F(RunCli, BadArgumentsNameTheProblem) {
  const std::string log = Dir() + "/bad.log";
  EXPECT_EQ(
      RunVinsm("run --cameras rear --dataset " + Dir() + "/data --out " + Dir() + "/bad", log), 2);
  EXPECT_NE(ReadFile(log).find("'rear'"), std::string::npos) << ReadFile(log);
  EXPECT_EQ(RunVinsm("run --cameras 7 --dataset " + Dir() + "/data --out " + Dir() + "/bad", log),
            2);
  EXPECT_NE(ReadFile(log).find("camera index 7"), std::string::npos) << ReadFile(log);
  EXPECT_EQ(RunVinsm("run --dataset " + Dir() + "/nothing.bag --out " + Dir() + "/bad", log), 2);
  EXPECT_NE(ReadFile(log).find("--rig"), std::string::npos) << ReadFile(log);
}

// Without a terminal: progress as plain lines (no carriage returns, no escape codes), the
// library's log messages as "level: message", the summary on stdout; frames.csv has one row
// per frame with the coordinator's budget and decision, matching the summary's counts.
TEST_F(RunCli, PlainProgressLinesAndFramesCsvWithoutTerminal) {
  const std::string out = Dir() + "/plain";
  const Output r = RunVinsmSplit("run --dataset " + Dir() + "/data --out " + out, out);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find('\r'), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\x1b'), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("info: initialized (static) at"), std::string::npos) << r.err;
  int progress_lines = 0;
  for (const std::string& line : Lines(r.err)) {
    if (StartsWith(line, "t = ")) {
      ++progress_lines;
      EXPECT_NE(line.find('%'), std::string::npos) << line;
    }
  }
  EXPECT_GE(progress_lines, 2) << r.err;  // 8 s of data: a line every 5 s
  EXPECT_NE(r.out.find("x real time)"), std::string::npos) << r.out;

  const std::vector<FrameRow> rows = ReadFrames(out + "/frames.csv");
  const std::string summary = ReadFile(out + "/summary.json");
  for (const std::string module : {"front", "top", "down"}) {
    int frames = 0;
    int dropped = 0;
    int min_budget = 1 << 30;
    int max_budget = 0;
    for (const FrameRow& f : rows) {
      if (f.module != module) continue;
      ++frames;
      dropped += f.decision == "drop";
      EXPECT_TRUE(f.decision == "insert" || f.decision == "attach" || f.decision == "drop")
          << f.decision;
      min_budget = std::min(min_budget, f.budget);
      max_budget = std::max(max_budget, f.budget);
    }
    EXPECT_EQ(frames, CameraCount(summary, module, "frames_received")) << module;
    EXPECT_EQ(dropped, CameraCount(summary, module, "frames_dropped")) << module;
    // The allocation follows the tracked counts: budgets move during the flight.
    EXPECT_GT(max_budget - min_budget, 10) << module;
  }
}

// --quiet: the summary on stdout and nothing else. --no-allocation: every camera's budget is
// total_features / 3 on every frame (frames.csv records what the coordinator allotted).
TEST_F(RunCli, QuietPrintsOnlyTheSummary) {
  const std::string out = Dir() + "/quiet";
  const Output r =
      RunVinsmSplit("run --quiet --no-allocation --dataset " + Dir() + "/data --out " + out, out);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const std::vector<std::string> lines = Lines(r.out);
  // Totals, the first initialization, table header, one row per camera.
  ASSERT_EQ(lines.size(), 6u) << r.out;
  EXPECT_NE(lines[0].find("poses"), std::string::npos) << r.out;
  EXPECT_TRUE(StartsWith(lines[1], "first initialization: ")) << r.out;
  EXPECT_TRUE(StartsWith(lines[2], "module")) << r.out;
  const std::vector<FrameRow> rows = ReadFrames(out + "/frames.csv");
  ASSERT_FALSE(rows.empty());
  const auto [lo, hi] =
      std::minmax_element(rows.begin(), rows.end(),
                          [](const FrameRow& a, const FrameRow& b) { return a.budget < b.budget; });
  EXPECT_LE(hi->budget - lo->budget, 1);  // FN / N, rounded so that the budgets sum to FN
}

// --verbose: one line per frame (as many as frames.csv rows) besides the progress lines.
TEST_F(RunCli, VerbosePrintsALinePerFrame) {
  const std::string out = Dir() + "/verbose";
  const Output r = RunVinsmSplit("run --verbose --dataset " + Dir() + "/data --out " + out, out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::map<std::string, int> frame_lines;
  for (const std::string& line : Lines(r.err)) {
    if (!StartsWith(line, "frame t = ")) continue;
    for (const char* module : {"front", "top", "down"}) {
      if (line.find(std::string(" ") + module + " ") != std::string::npos) ++frame_lines[module];
    }
    EXPECT_NE(line.find("budget"), std::string::npos) << line;
  }
  std::map<std::string, int> frame_rows;
  for (const FrameRow& f : ReadFrames(out + "/frames.csv")) ++frame_rows[f.module];
  EXPECT_EQ(frame_lines, frame_rows);
  EXPECT_NE(r.err.find("t = "), std::string::npos) << "no progress lines";
}

// On a terminal (util-linux `script` gives the run a pseudo-terminal): one bar redrawn in place
// with percent, rate and ETA, ending at 100 % on its own line; no plain progress lines.
TEST_F(RunCli, TerminalShowsOneUpdatingBar) {
  if (!std::filesystem::exists("/usr/bin/script")) GTEST_SKIP() << "/usr/bin/script not found";
  const std::string out = Dir() + "/tty";
  const std::string command =
      kVinsm + " run --dataset " + Dir() + "/data --out " + out + " > " + out + ".out";
  const int status =
      std::system(("/usr/bin/script -qec '" + command + "' /dev/null > " + out + ".tty").c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadFile(out + ".tty");
  const std::string tty = ReadFile(out + ".tty");
  EXPECT_GT(std::count(tty.begin(), tty.end(), '\r'), 3) << tty;
  EXPECT_NE(tty.find("% "), std::string::npos) << tty;
  EXPECT_NE(tty.find("ETA "), std::string::npos) << tty;
  EXPECT_NE(tty.find("x  ETA"), std::string::npos) << "no rate: " << tty;
  EXPECT_EQ(tty.find("\nt = "), std::string::npos) << "plain progress lines on a terminal";
  // The last redraw is the finished bar, then a newline.
  const std::size_t last = tty.rfind('\r', tty.find_last_not_of("\r\n"));
  ASSERT_NE(last, std::string::npos);
  EXPECT_NE(tty.find("100%", last), std::string::npos) << tty.substr(last);
  EXPECT_NE(ReadFile(out + ".out").find("poses"), std::string::npos);
}

// Every error is exactly one line "vinsm: error: ..." on stderr, nothing on stdout, status 2.
TEST_F(RunCli, ErrorsAreOneLine) {
  const std::string data = Dir() + "/data";
  const std::string bad = Dir() + "/err";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"run --dataset " + data, "--out"},
      {"run --dataset " + data + " --out " + bad + " --frobnicate", "--frobnicate"},
      {"run --dataset " + Dir() + "/missing --out " + bad, "missing"},
      {"run --quiet --verbose --dataset " + data + " --out " + bad, "--verbose"},
      {"run --cameras rear --dataset " + data + " --out " + bad, "'rear'"},
      {"", "subcommand"},
  };
  for (const auto& [args, names] : cases) {
    const Output r = RunVinsmSplit(args, bad);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_TRUE(StartsWith(r.err, "vinsm: error: ")) << args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\n" << r.err;
    EXPECT_NE(r.err.find(names), std::string::npos) << args << "\n" << r.err;
    EXPECT_TRUE(r.out.empty()) << args << "\n" << r.out;
  }
}

// The integer after the first `"key": ` in summary.json (-1 when absent).
int SummaryInt(const std::string& summary, const std::string& key) {
  const std::size_t k = summary.find("\"" + key + "\": ");
  return k == std::string::npos ? -1 : std::stoi(summary.substr(k + key.size() + 4));
}

// Lines of `text` that start with `prefix`.
std::vector<std::string> LinesStartingWith(const std::string& text, const std::string& prefix) {
  std::vector<std::string> out;
  for (const std::string& line : Lines(text)) {
    if (StartsWith(line, prefix)) out.push_back(line);
  }
  return out;
}

// The hand-held phone case of issue 22, simulated: one monocular camera, 30 Hz, stamps with
// 3 ms jitter, held in the hand (yaw swings of +-35 deg, a few cm of translation), and a rig.yaml
// whose T_imu_cam is 90 deg off (the camera given as facing left). Ceres' Levenberg-Marquardt
// fails to factor a step of this near-pure-rotation window (today once, in the 8 s), and every
// frame's stamp trips the input guard's jitter check. Neither reaches the console raw: no glog
// line (nor glog's "Logging before InitGoogleLogging()"), one counted line per kind whose count is
// summary.json's; --verbose lists each occurrence. About 5 s of CPU per run.
TEST(RunCliPhoneLike, SolverAndJitterWarningsAreCountedNotPrintedRaw) {
  const std::string dir = testing::MakeTempDir("run_cli_phone");
  std::ofstream(dir + "/phone.yaml") << R"(name: phone_like
description: hand-held monocular camera, mostly rotation
seed: 1
scene: {kind: box_room, min_corner: [-5, -5, 0], max_corner: [5, 5, 3.2], num_obstacles: 6,
        seed: 11}
imu: {rate_hz: 200, initial_gyro_bias: [0.002, -0.001, 0.003],
      initial_accel_bias: [0.02, -0.03, 0.05]}
render: {noise_sigma: 2.0}
cameras:
  - {id: front, type: mono, facing: front, position: [0.10, 0.0, 0.02], width: 320, height: 240,
     hfov_deg: 70, rate_hz: 30, phase: 0.0, jitter: 0.003}
trajectory:
  waypoints:  # [t s, x m, y m, z m, yaw deg(, pitch deg, roll deg)]
    - [0.0, 0.0, 0.0, 1.4, 0]
    - [1.0, 0.0, 0.0, 1.4, 0]
    - [2.0, 0.05, 0.02, 1.42, 35, 10, -8]
    - [3.0, 0.0, -0.03, 1.38, -30, -10, 8]
    - [4.0, 0.04, 0.03, 1.41, 30, 8, 10]
    - [5.0, -0.02, 0.0, 1.39, -35, -8, -10]
    - [6.0, 0.03, 0.02, 1.4, 25, 10, 5]
    - [7.0, 0.0, 0.0, 1.4, -20, -5, -5]
    - [8.0, 0.0, 0.0, 1.4, 0]
)";
  ASSERT_EQ(
      RunVinsm("sim --scenario " + dir + "/phone.yaml --out " + dir + "/data", dir + "/sim.log"), 0)
      << ReadFile(dir + "/sim.log");
  // The given extrinsic turned by 90 deg about the body z axis: optical axis +y instead of +x.
  std::string rig = ReadFile(dir + "/data/rig.yaml");
  const std::string facing_front = "      - [0, 0, 1, 0.1]\n      - [-1, 0, 0, 0]\n";
  const std::size_t at = rig.find(facing_front);
  ASSERT_NE(at, std::string::npos) << rig;
  rig.replace(at, facing_front.size(), "      - [1, 0, 0, 0.1]\n      - [0, 0, 1, 0]\n");
  std::ofstream(dir + "/rig_90deg_off.yaml") << rig;
  // The dynamic initializer's checks catch the wrong extrinsic; the static path (the phone
  // rests for 1 s) starts from the IMU alone and would not (docs/BACKEND.md, "Known limits").
  std::string config = ReadFile(dir + "/data/estimator.yaml");
  const std::string static_init = "  static_init: true\n";
  const std::size_t key = config.find(static_init);
  ASSERT_NE(key, std::string::npos) << config;
  config.replace(key, static_init.size(), "  static_init: false\n");
  std::ofstream(dir + "/dynamic_init.yaml") << config;
  const std::string run = "run --rig " + dir + "/rig_90deg_off.yaml --config " + dir +
                          "/dynamic_init.yaml --dataset " + dir + "/data";

  const std::regex glog_line(R"((^|\n)[IWEF]\d{4,8} \d\d:\d\d:\d\d\.\d{6} +\d+ [^ ]+:\d+\])");
  const Output r = RunVinsmSplit(run + " --out " + dir + "/normal", dir + "/normal");
  EXPECT_FALSE(std::regex_search(r.err, glog_line)) << r.err;
  EXPECT_EQ(r.err.find("InitGoogleLogging"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("InitGoogleLogging"), std::string::npos) << r.out;
  const std::string summary = ReadFile(dir + "/normal/summary.json");
  const int failures = SummaryInt(summary, "solver_linear_failures");
  const int jitter = SummaryInt(summary, "frame_jitter");
  EXPECT_GE(failures, 1) << summary;
  EXPECT_GT(jitter, 100) << summary;  // 240 frames with 3 ms jitter at a 33 ms period
  const std::vector<std::string> solver_lines =
      LinesStartingWith(r.err, "warning: solver_linear_failures: ");
  ASSERT_EQ(solver_lines.size(), 1u) << r.err;
  EXPECT_TRUE(StartsWith(
      solver_lines[0], "warning: solver_linear_failures: " + std::to_string(failures) + " time(s)"))
      << solver_lines[0];
  EXPECT_NE(solver_lines[0].find("Linear solver failure"), std::string::npos) << solver_lines[0];
  const std::vector<std::string> jitter_lines = LinesStartingWith(r.err, "warning: frame_jitter:");
  ASSERT_EQ(jitter_lines.size(), 1u) << r.err;
  EXPECT_TRUE(StartsWith(jitter_lines[0], "warning: frame_jitter: " + std::to_string(jitter) +
                                              " warnings; the first: t = "))
      << jitter_lines[0];
  EXPECT_TRUE(LinesStartingWith(r.err, "warning: ceres: ").empty()) << r.err;
  // The run never initializes; the final message says what the initializer measured and which
  // check rejected its furthest attempt (issue 22), so a calibration problem is not mistaken
  // for too little motion.
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("never initialized"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("attempt(s), best parallax"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rejected by the "), std::string::npos) << r.err;

  // --verbose: every occurrence, the solver's as "warning: ceres: file.cc:line] text".
  const Output v = RunVinsmSplit(run + " --verbose --out " + dir + "/verbose", dir + "/verbose");
  EXPECT_FALSE(std::regex_search(v.err, glog_line)) << v.err;
  EXPECT_EQ(LinesStartingWith(v.err, "warning: ceres: ").size(), static_cast<std::size_t>(failures))
      << v.err;
  EXPECT_EQ(LinesStartingWith(v.err, "warning: frame_jitter: t = ").size(),
            static_cast<std::size_t>(jitter));
}

// README.md's annotated rig.yaml is config/quadrotor_3cam/rig.yaml as the loader reads it
// (`vinsm info` prints every parsed value), so the README's keys cannot drift from the loader's.
TEST(Readme, RigExampleReadsAsTheQuadrotorRig) {
  const std::string source = VINSM_SOURCE_DIR;
  const std::string readme = ReadFile(source + "/README.md");
  const std::size_t section = readme.find("\n## rig.yaml");
  ASSERT_NE(section, std::string::npos) << "README.md has no rig.yaml section";
  const std::size_t begin = readme.find("```yaml\n", section);
  ASSERT_NE(begin, std::string::npos);
  const std::size_t end = readme.find("\n```", begin + 8);
  ASSERT_NE(end, std::string::npos);
  const std::string dir = testing::MakeTempDir("readme_rig");
  std::ofstream(dir + "/rig.yaml") << readme.substr(begin + 8, end + 1 - (begin + 8));
  // The first line of `vinsm info` names the file; the rest is the parsed rig.
  const auto parsed = [&](const std::string& path, const std::string& log) {
    const Output r = RunVinsmSplit("info " + path, log);
    EXPECT_EQ(r.code, 0) << path << ": " << r.err;
    return r.out.substr(std::min(r.out.size(), r.out.find('\n') + 1));
  };
  const std::string from_readme = parsed(dir + "/rig.yaml", dir + "/readme");
  EXPECT_NE(from_readme.find("modules: 3"), std::string::npos) << from_readme;
  EXPECT_EQ(from_readme, parsed(source + "/config/quadrotor_3cam/rig.yaml", dir + "/config"));
}

}  // namespace
}  // namespace vinsm
