// CSV readers of the ASL format: happy paths, one test per kind of bad row, real EuRoC files.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io_test_util.h"
#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"

namespace vinsm {
namespace {

using testing::CountMessages;
using testing::DumpMessages;
using testing::MakeTempDir;
using testing::WriteText;

constexpr const char* kImuHeader =
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n";

std::string Fmt17(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// Writes `body` (after the EuRoC header) to a fresh IMU file and reads it.
struct ImuCase {
  std::string path;
  Diagnostics diag;
  std::vector<ImuSample> samples;
};

void ReadImuText(const std::string& test, const std::string& body, ImuCase* c) {
  c->path = MakeTempDir(test) + "/data.csv";
  WriteText(c->path, std::string(kImuHeader) + body);
  c->samples = ReadAslImu(c->path, &c->diag);
}

TEST(AslCsv, ImuParsesRandomValuesExactlyWithSpacesAndCrlf) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-300, 300);
  std::vector<ImuSample> expected(50);
  std::string body;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    ImuSample& s = expected[i];
    s.t_ns = 1403715273262142976LL + static_cast<std::int64_t>(i) * 5000000;
    for (int k = 0; k < 3; ++k) {
      s.gyro[k] = std::ldexp(mantissa(rng), exponent(rng) / 10);
      s.accel[k] = std::ldexp(mantissa(rng), exponent(rng));
    }
    // Alternate separators ", " / "," / ",\t" and line endings CRLF / LF.
    const std::string sep = i % 3 == 0 ? ", " : (i % 3 == 1 ? "," : ",\t");
    body += std::to_string(s.t_ns);
    for (int k = 0; k < 3; ++k) body += sep + Fmt17(s.gyro[k]);
    for (int k = 0; k < 3; ++k) body += sep + Fmt17(s.accel[k]);
    body += i % 2 == 0 ? "\r\n" : "\n";
  }
  ImuCase c;
  ReadImuText("imu_random", body, &c);
  EXPECT_EQ(c.diag.Total(), 0u) << DumpMessages(c.diag);
  ASSERT_EQ(c.samples.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(c.samples[i].t_ns, expected[i].t_ns);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(c.samples[i].gyro[k], expected[i].gyro[k]) << i;
      EXPECT_EQ(c.samples[i].accel[k], expected[i].accel[k]) << i;
    }
  }
}

TEST(AslCsv, ImuTruncatedRowIsSkippedAndNamed) {
  ImuCase c;
  ReadImuText("imu_truncated",
              "1000,0.1,0.2,0.3,1,2,3\n"
              "2000,0.1,0.2,0.3,1,2\n"  // line 3: six fields
              "3000,0.1,0.2,0.3,1,2,3\n",
              &c);
  EXPECT_EQ(c.diag.Count("truncated_row"), 1u);
  EXPECT_EQ(c.diag.Total(), 1u) << DumpMessages(c.diag);
  EXPECT_EQ(CountMessages(c.diag, "truncated_row", {c.path + ":3:"}), 1) << DumpMessages(c.diag);
  ASSERT_EQ(c.samples.size(), 2u);
  EXPECT_EQ(c.samples[0].t_ns, 1000);
  EXPECT_EQ(c.samples[1].t_ns, 3000);
}

TEST(AslCsv, ImuExtraFieldsRowIsSkipped) {
  ImuCase c;
  ReadImuText("imu_extra", "1000,0.1,0.2,0.3,1,2,3,4\n2000,0.1,0.2,0.3,1,2,3\n", &c);
  EXPECT_EQ(c.diag.Count("extra_fields"), 1u);
  EXPECT_EQ(CountMessages(c.diag, "extra_fields", {c.path + ":2:"}), 1) << DumpMessages(c.diag);
  ASSERT_EQ(c.samples.size(), 1u);
  EXPECT_EQ(c.samples[0].t_ns, 2000);
}

TEST(AslCsv, ImuUnparsableNumbersAreSkippedAndNamed) {
  ImuCase c;
  ReadImuText("imu_bad_number",
              "1000,0.1,0.2,0.3,1,2,3\n"
              "2000,0.1,0.2x,0.3,1,2,3\n"   // line 3: trailing garbage
              "30a0,0.1,0.2,0.3,1,2,3\n"    // line 4: bad stamp
              "4000,0.1,0.2,,1,2,3\n"       // line 5: empty field
              "5000.5,0.1,0.2,0.3,1,2,3\n"  // line 6: fractional stamp
              "6000,0.1,0.2,0.3,1,2,+3\n",  // '+' accepted
              &c);
  EXPECT_EQ(c.diag.Count("bad_number"), 4u) << DumpMessages(c.diag);
  EXPECT_EQ(c.diag.Total(), 4u);
  for (int line : {3, 4, 5, 6}) {
    EXPECT_EQ(CountMessages(c.diag, "bad_number", {c.path + ":" + std::to_string(line) + ":"}), 1)
        << line << "\n"
        << DumpMessages(c.diag);
  }
  EXPECT_EQ(CountMessages(c.diag, "bad_number", {"'0.2x'", "w_y"}), 1) << DumpMessages(c.diag);
  ASSERT_EQ(c.samples.size(), 2u);
  EXPECT_EQ(c.samples[1].t_ns, 6000);
  EXPECT_EQ(c.samples[1].accel.z(), 3.0);
}

TEST(AslCsv, ImuNanAndInfAreSkippedAndNamed) {
  ImuCase c;
  ReadImuText("imu_non_finite",
              "1000,0.1,0.2,0.3,1,2,3\n"
              "2000,nan,0.2,0.3,1,2,3\n"     // line 3
              "3000,0.1,0.2,0.3,inf,2,3\n"   // line 4
              "4000,0.1,0.2,0.3,1,-inf,3\n"  // line 5
              "5000,0.1,NaN,0.3,1,2,3\n"     // line 6
              "6000,0.1,0.2,0.3,1,2,3\n",
              &c);
  EXPECT_EQ(c.diag.Count("non_finite"), 4u) << DumpMessages(c.diag);
  EXPECT_EQ(c.diag.Total(), 4u) << DumpMessages(c.diag);
  for (int line : {3, 4, 5, 6}) {
    EXPECT_EQ(CountMessages(c.diag, "non_finite", {c.path + ":" + std::to_string(line) + ":"}), 1)
        << line << "\n"
        << DumpMessages(c.diag);
  }
  ASSERT_EQ(c.samples.size(), 2u);
  for (const ImuSample& s : c.samples) EXPECT_TRUE(s.gyro.allFinite() && s.accel.allFinite());
}

TEST(AslCsv, ImuNonMonotonicTimestampsAreSkippedAndNamed) {
  ImuCase c;
  ReadImuText("imu_non_monotonic",
              "1000,0.1,0.2,0.3,1,2,3\n"
              "2000,0.1,0.2,0.3,1,2,3\n"
              "2000,0.1,0.2,0.3,1,2,3\n"  // line 4: repeated
              "1500,0.1,0.2,0.3,1,2,3\n"  // line 5: backwards
              "2500,0.1,0.2,0.3,1,2,3\n",
              &c);
  EXPECT_EQ(c.diag.Count("non_monotonic_time"), 2u) << DumpMessages(c.diag);
  EXPECT_EQ(c.diag.Total(), 2u);
  EXPECT_EQ(CountMessages(c.diag, "non_monotonic_time", {c.path + ":4:"}), 1);
  EXPECT_EQ(CountMessages(c.diag, "non_monotonic_time", {c.path + ":5:"}), 1);
  ASSERT_EQ(c.samples.size(), 3u);
  EXPECT_EQ(c.samples[2].t_ns, 2500);
}

TEST(AslCsv, ImuAfterSkippedRowMonotonicityUsesLastAcceptedStamp) {
  // A bad row does not advance the stamp: 1500 after a skipped 3000 is still accepted.
  ImuCase c;
  ReadImuText("imu_skip_stamp", "1000,0,0,0,0,0,0\n3000,nan,0,0,0,0,0\n1500,0,0,0,0,0,0\n", &c);
  EXPECT_EQ(c.diag.Count("non_finite"), 1u);
  EXPECT_EQ(c.diag.Count("non_monotonic_time"), 0u);
  EXPECT_EQ(c.samples.size(), 2u);
}

TEST(AslCsv, NullDiagnosticsStillSkipsBadRows) {
  const std::string path = MakeTempDir("imu_null_diag") + "/data.csv";
  WriteText(path, "1000,0,0,0,0,0,0\n2000,0,0\n");
  EXPECT_EQ(ReadAslImu(path, nullptr).size(), 1u);
}

TEST(AslCsv, MissingFilesThrowNamingThePath) {
  const std::string path = MakeTempDir("csv_missing") + "/nowhere/data.csv";
  Diagnostics diag;
  for (int reader = 0; reader < 3; ++reader) {
    try {
      if (reader == 0) ReadAslImu(path, &diag);
      if (reader == 1) ReadAslImageList(path, &diag);
      if (reader == 2) ReadAslGroundTruth(path, &diag);
      ADD_FAILURE() << "reader " << reader << " did not throw";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
}

TEST(AslCsv, ImageListParsesAndSkipsBadRows) {
  const std::string path = MakeTempDir("image_list") + "/data.csv";
  WriteText(path,
            "#timestamp [ns],filename\r\n"
            "100, 100.png\r\n"     // 2: space after comma, CRLF
            "200\r\n"              // 3: truncated
            "2x0,200.png\n"        // 4: bad stamp
            "300,300.png\n"        // 5
            "300,300b.png\n"       // 6: repeated stamp
            "400,\n"               // 7: empty filename
            "500,500.png,extra\n"  // 8: extra field
            "\n"                   // 9: blank line ignored
            "600,600.png");        // 10: no final newline
  Diagnostics diag;
  const std::vector<ImageEntry> list = ReadAslImageList(path, &diag);
  ASSERT_EQ(list.size(), 3u) << DumpMessages(diag);
  EXPECT_EQ(list[0].t_ns, 100);
  EXPECT_EQ(list[0].filename, "100.png");
  EXPECT_EQ(list[0].line, 2u);
  EXPECT_EQ(list[1].filename, "300.png");
  EXPECT_EQ(list[1].line, 5u);
  EXPECT_EQ(list[2].filename, "600.png");
  EXPECT_EQ(list[2].line, 10u);
  EXPECT_EQ(diag.Count("truncated_row"), 2u);
  EXPECT_EQ(diag.Count("bad_number"), 1u);
  EXPECT_EQ(diag.Count("non_monotonic_time"), 1u);
  EXPECT_EQ(diag.Count("extra_fields"), 1u);
  EXPECT_EQ(diag.Total(), 5u);
  for (int line : {3, 4, 6, 7, 8}) {
    int n = 0;
    for (const char* kind : {"truncated_row", "bad_number", "non_monotonic_time", "extra_fields"}) {
      n += CountMessages(diag, kind, {path + ":" + std::to_string(line) + ":"});
    }
    EXPECT_EQ(n, 1) << line << "\n" << DumpMessages(diag);
  }
}

TEST(AslCsv, GroundTruthParsesEurocHeaderAndValues) {
  const std::string path = MakeTempDir("gt_parse") + "/data.csv";
  const double q[4] = {0.161996, 0.789985, -0.205376, 0.554528};
  WriteText(path,
            "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], "
            "q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], "
            "b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], "
            "b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n"
            "1403715524907143168,0.515356,1.996773,0.971104,0.161996,0.789985,-0.205376,"
            "0.554528,-0.002276,-0.009616,-0.005214,-0.002153,0.020744,0.075806,-0.013337,"
            "0.103464,0.093086\n"
            "1403715524912143104,1,2,3,0,0,0,0,0,0,0,0,0,0,0,0,0\n"    // zero quaternion
            "1403715524917143040,1,2,3,1,0,0,0,4,5,6,7,8,9,10,11\n");  // truncated
  Diagnostics diag;
  const std::vector<GroundTruthState> gt = ReadAslGroundTruth(path, &diag);
  ASSERT_EQ(gt.size(), 1u) << DumpMessages(diag);
  EXPECT_EQ(gt[0].t_ns, 1403715524907143168LL);
  EXPECT_EQ(gt[0].T_w_b.p, Eigen::Vector3d(0.515356, 1.996773, 0.971104));
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  EXPECT_NEAR(gt[0].T_w_b.q.w(), q[0] / norm, 1e-15);
  EXPECT_NEAR(gt[0].T_w_b.q.x(), q[1] / norm, 1e-15);
  EXPECT_NEAR(gt[0].T_w_b.q.y(), q[2] / norm, 1e-15);
  EXPECT_NEAR(gt[0].T_w_b.q.z(), q[3] / norm, 1e-15);
  EXPECT_EQ(gt[0].v_w, Eigen::Vector3d(-0.002276, -0.009616, -0.005214));
  EXPECT_EQ(gt[0].b_g, Eigen::Vector3d(-0.002153, 0.020744, 0.075806));
  EXPECT_EQ(gt[0].b_a, Eigen::Vector3d(-0.013337, 0.103464, 0.093086));
  EXPECT_EQ(diag.Count("bad_quaternion"), 1u);
  EXPECT_EQ(CountMessages(diag, "bad_quaternion", {path + ":3:"}), 1) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "truncated_row", {path + ":4:"}), 1) << DumpMessages(diag);
}

// Data rows of a CSV counted independently of the reader (non-empty lines not starting '#').
std::size_t CountDataRows(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::size_t n = 0;
  while (std::getline(in, line)) n += (!line.empty() && line[0] != '#') ? 1 : 0;
  return n;
}

TEST(AslCsv, RealEurocImuFileIsReadCompletelyAndFast) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string path = data + "/euroc_micro/mav0/imu0/data.csv";
  const std::size_t rows = CountDataRows(path);
  ASSERT_GT(rows, 20000u);

  // Best of three, on CPU time: the machine is shared, so wall time measures the neighbours.
  double best_cpu_ms = 1e9;
  double best_wall_ms = 1e9;
  std::vector<ImuSample> samples;
  Diagnostics diag;
  for (int run = 0; run < 3; ++run) {
    diag = Diagnostics();
    const std::clock_t c0 = std::clock();
    const auto t0 = std::chrono::steady_clock::now();
    samples = ReadAslImu(path, &diag);
    const auto t1 = std::chrono::steady_clock::now();
    const std::clock_t c1 = std::clock();
    best_cpu_ms = std::min(best_cpu_ms, 1000.0 * static_cast<double>(c1 - c0) / CLOCKS_PER_SEC);
    best_wall_ms =
        std::min(best_wall_ms, std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  ::testing::Test::RecordProperty("read_cpu_ms", std::to_string(best_cpu_ms));
  std::printf("ReadAslImu: %zu rows in %.2f ms CPU (%.2f ms wall)\n", samples.size(), best_cpu_ms,
              best_wall_ms);
  EXPECT_EQ(diag.Total(), 0u) << DumpMessages(diag);
  ASSERT_EQ(samples.size(), rows);
#ifdef NDEBUG
  EXPECT_LT(best_cpu_ms, 100.0);
#endif

  // The first data row, parsed here with strtod, matches exactly.
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line) && line[0] == '#') {
  }
  std::vector<double> v;
  char* p = line.data();
  const long long t = std::strtoll(p, &p, 10);
  while (*p == ',') v.push_back(std::strtod(p + 1, &p));
  ASSERT_EQ(v.size(), 6u);
  EXPECT_EQ(samples[0].t_ns, t);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(samples[0].gyro[k], v[static_cast<std::size_t>(k)]);
    EXPECT_EQ(samples[0].accel[k], v[static_cast<std::size_t>(k) + 3]);
  }
  for (std::size_t i = 1; i < samples.size(); ++i) ASSERT_GT(samples[i].t_ns, samples[i - 1].t_ns);
}

TEST(AslCsv, RealEurocGroundTruthIsReadCompletely) {
  VINSM_REQUIRE_SHARED_DATA(data);
  for (const char* seq : {"V1_02_medium", "V2_01_easy", "MH_04_difficult"}) {
    const std::string path =
        data + "/euroc_motion/" + seq + "/mav0/state_groundtruth_estimate0/data.csv";
    Diagnostics diag;
    const std::vector<GroundTruthState> gt = ReadAslGroundTruth(path, &diag);
    EXPECT_EQ(diag.Total(), 0u) << seq << "\n" << DumpMessages(diag);
    EXPECT_EQ(gt.size(), CountDataRows(path)) << seq;
    for (const GroundTruthState& s : gt) ASSERT_NEAR(s.T_w_b.q.norm(), 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace vinsm
