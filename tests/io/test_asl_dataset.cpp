// OpenAslDataset: synthetic round trips through AslWriter, the real euroc_micro clip, and one
// test per kind of bad input.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "io_test_util.h"
#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;
using testing::CountMessages;
using testing::DumpMessages;
using testing::MakeTempDir;
using testing::MonoModule;
using testing::RgbdModule;
using testing::StereoModule;
using testing::WriteText;

bool SameMat(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  return a.empty() || cv::norm(a, b, cv::NORM_INF) == 0.0;
}

std::vector<Measurement> Drain(MeasurementSource* source) {
  std::vector<Measurement> out;
  while (std::optional<Measurement> m = source->Next()) out.push_back(std::move(*m));
  return out;
}

std::vector<CameraFrame> Frames(const std::vector<Measurement>& all, int module) {
  std::vector<CameraFrame> out;
  for (const Measurement& m : all) {
    if (const auto* f = std::get_if<CameraFrame>(&m); f && f->module == module) out.push_back(*f);
  }
  return out;
}

std::vector<ImuSample> Imu(const std::vector<Measurement>& all) {
  std::vector<ImuSample> out;
  for (const Measurement& m : all) {
    if (const auto* s = std::get_if<ImuSample>(&m)) out.push_back(*s);
  }
  return out;
}

// Order key of the stream contract: time, then IMU before frames, then module index.
std::tuple<std::int64_t, int> OrderKey(const Measurement& m) {
  if (const auto* f = std::get_if<CameraFrame>(&m)) return {f->t_ns, f->module};
  return {MeasurementTime(m), -1};
}

void ExpectStreamOrdered(const std::vector<Measurement>& all) {
  for (std::size_t i = 1; i < all.size(); ++i) {
    ASSERT_LT(OrderKey(all[i - 1]), OrderKey(all[i])) << "item " << i;
  }
}

cv::Mat RandomImage(std::mt19937* rng, int rows, int cols, int type) {
  cv::Mat m(rows, cols, type);
  const int max = type == CV_16UC1 ? 65535 : 255;
  std::uniform_int_distribution<int> d(0, max);
  if (type == CV_16UC1) {
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c)
        m.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(d(*rng));
  } else {
    auto* p = m.ptr<std::uint8_t>();
    for (std::size_t i = 0; i < m.total() * m.elemSize(); ++i)
      p[i] = static_cast<std::uint8_t>(d(*rng));
  }
  return m;
}

// A synthetic three-module dataset: stereo (cam0/cam1) at 20 Hz, RGB-D (rgb0/depth0) at 10 Hz
// with stamps equal to the stereo ones (module ties), mono (cam2) at 8 Hz offset; IMU at 200 Hz
// sharing stamps with the stereo frames (IMU/frame ties).
struct Synthetic {
  RigConfig rig;
  std::vector<ImuSample> imu;
  std::map<int, std::vector<std::int64_t>> stamps;                      // per module
  std::map<std::pair<int, std::int64_t>, std::vector<cv::Mat>> images;  // left/right/depth
};

constexpr std::int64_t kT0 = 1403715273262142976LL;

Synthetic WriteSynthetic(const std::string& dir, int png_compression = 1) {
  Synthetic s;
  s.rig.modules = {StereoModule("front", "cam0", "cam1"), RgbdModule("down", "rgb0", "depth0"),
                   MonoModule("side", "cam2")};
  std::mt19937 rng(42);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 100; ++i) {  // 0.5 s
    ImuSample& x = s.imu.emplace_back();
    x.t_ns = kT0 + i * 5000000LL;
    // Random doubles with full mantissas and spread exponents, to test exact round trips.
    x.gyro = Eigen::Vector3d(n(rng), n(rng) * 1e-7, n(rng) * 1e3);
    x.accel = Eigen::Vector3d(n(rng) + 9.81, n(rng) * 1e-300, std::exp(n(rng) * 50));
  }
  for (int i = 0; i < 10; ++i) s.stamps[0].push_back(kT0 + i * 50000000LL);
  for (int i = 0; i < 5; ++i) s.stamps[1].push_back(kT0 + i * 100000000LL);
  for (int i = 0; i < 4; ++i) s.stamps[2].push_back(kT0 + 12345678LL + i * 125000000LL);

  AslWriterOptions options;
  options.png_compression = png_compression;
  AslWriter w(dir, options);
  for (const ImuSample& x : s.imu) w.WriteImu(x);
  for (std::int64_t t : s.stamps[0]) {
    auto& im = s.images[{0, t}];
    im = {RandomImage(&rng, 24, 32, CV_8UC1), RandomImage(&rng, 24, 32, CV_8UC1)};
    w.WriteImage("cam0", t, im[0]);
    w.WriteImage("cam1", t, im[1]);
  }
  for (std::int64_t t : s.stamps[1]) {
    auto& im = s.images[{1, t}];
    im = {RandomImage(&rng, 20, 30, CV_8UC3), RandomImage(&rng, 20, 30, CV_16UC1)};
    w.WriteImage("rgb0", t, im[0]);
    w.WriteImage("depth0", t, im[1]);
  }
  for (std::int64_t t : s.stamps[2]) {
    auto& im = s.images[{2, t}];
    im = {RandomImage(&rng, 16, 16, CV_8UC1)};
    w.WriteImage("cam2", t, im[0]);
  }
  w.Close();
  return s;
}

TEST(AslDataset, RoundTripThreeModulesGrey) {
  const std::string dir = MakeTempDir("asl_roundtrip");
  const Synthetic s = WriteSynthetic(dir);
  auto source = OpenAslDataset(dir, s.rig);
  const std::size_t expected_items = s.imu.size() + 10 + 5 + 4;
  EXPECT_EQ(source->SizeHint(), expected_items);
  const std::vector<Measurement> all = Drain(source.get());
  EXPECT_EQ(source->diagnostics().Total(), 0u) << DumpMessages(source->diagnostics());
  ASSERT_EQ(all.size(), expected_items);
  ExpectStreamOrdered(all);

  // At kT0 an IMU sample, a stereo frame and an RGB-D frame share the stamp.
  ASSERT_TRUE(std::holds_alternative<ImuSample>(all[0]));
  ASSERT_TRUE(std::holds_alternative<CameraFrame>(all[1]));
  ASSERT_TRUE(std::holds_alternative<CameraFrame>(all[2]));
  EXPECT_EQ(std::get<CameraFrame>(all[1]).module, 0);
  EXPECT_EQ(std::get<CameraFrame>(all[2]).module, 1);
  EXPECT_EQ(MeasurementTime(all[2]), kT0);

  const std::vector<ImuSample> imu = Imu(all);
  ASSERT_EQ(imu.size(), s.imu.size());
  for (std::size_t i = 0; i < imu.size(); ++i) {
    EXPECT_EQ(imu[i].t_ns, s.imu[i].t_ns);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(imu[i].gyro[k], s.imu[i].gyro[k]) << i;
      EXPECT_EQ(imu[i].accel[k], s.imu[i].accel[k]) << i;
    }
  }
  for (int m = 0; m < 3; ++m) {
    const std::vector<CameraFrame> frames = Frames(all, m);
    ASSERT_EQ(frames.size(), s.stamps.at(m).size()) << m;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const CameraFrame& f = frames[i];
      EXPECT_EQ(f.t_ns, s.stamps.at(m)[i]);
      const std::vector<cv::Mat>& im = s.images.at({m, f.t_ns});
      if (m == 1) {
        // Colour is loaded as grey by default; depth is bit-exact.
        EXPECT_EQ(f.image.type(), CV_8UC1);
        EXPECT_EQ(f.image.size(), im[0].size());
        EXPECT_TRUE(SameMat(f.depth, im[1])) << "depth " << i;
        EXPECT_TRUE(f.image_right.empty());
      } else {
        EXPECT_TRUE(SameMat(f.image, im[0])) << "module " << m << " frame " << i;
        EXPECT_TRUE(m == 0 ? SameMat(f.image_right, im[1]) : f.image_right.empty());
        EXPECT_TRUE(f.depth.empty());
      }
    }
  }
  EXPECT_FALSE(source->Next().has_value());
}

TEST(AslDataset, RoundTripColourKeepsBgr) {
  const std::string dir = MakeTempDir("asl_roundtrip_colour");
  const Synthetic s = WriteSynthetic(dir, 9);
  AslReaderOptions options;
  options.colour = true;
  auto source = OpenAslDataset(dir, s.rig, options);
  const std::vector<Measurement> all = Drain(source.get());
  const std::vector<CameraFrame> rgbd = Frames(all, 1);
  ASSERT_EQ(rgbd.size(), 5u);
  for (const CameraFrame& f : rgbd) {
    EXPECT_TRUE(SameMat(f.image, s.images.at({1, f.t_ns})[0]));
    EXPECT_TRUE(SameMat(f.depth, s.images.at({1, f.t_ns})[1]));
  }
  // A grey file read in colour mode has three equal channels equal to the original.
  const CameraFrame mono = Frames(all, 2).at(0);
  ASSERT_EQ(mono.image.type(), CV_8UC3);
  cv::Mat channels[3];
  cv::split(mono.image, channels);
  for (const cv::Mat& c : channels) EXPECT_TRUE(SameMat(c, s.images.at({2, mono.t_ns})[0]));
}

TEST(AslDataset, WithoutImagesGivesSameFramesWithEmptyImages) {
  const std::string dir = MakeTempDir("asl_no_images");
  const Synthetic s = WriteSynthetic(dir);
  AslReaderOptions options;
  options.load_images = false;
  auto source = OpenAslDataset(dir, s.rig, options);
  const std::vector<Measurement> all = Drain(source.get());
  ASSERT_EQ(all.size(), source->SizeHint());
  ExpectStreamOrdered(all);
  for (int m = 0; m < 3; ++m) {
    const std::vector<CameraFrame> frames = Frames(all, m);
    ASSERT_EQ(frames.size(), s.stamps.at(m).size());
    for (const CameraFrame& f : frames) {
      EXPECT_TRUE(f.image.empty() && f.image_right.empty() && f.depth.empty());
    }
  }
}

TEST(AslDataset, GroundTruthRoundTrip) {
  const std::string dir = MakeTempDir("asl_gt");
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<GroundTruthState> written(20);
  {
    AslWriter w(dir);
    for (std::size_t i = 0; i < written.size(); ++i) {
      GroundTruthState& g = written[i];
      g.t_ns = kT0 + static_cast<std::int64_t>(i) * 5000000;
      g.T_w_b = Pose3(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)),
                      Eigen::Vector3d(n(rng), n(rng), n(rng)));
      g.v_w = Eigen::Vector3d(n(rng), n(rng), n(rng));
      g.b_g = Eigen::Vector3d(n(rng), n(rng), n(rng)) * 1e-3;
      g.b_a = Eigen::Vector3d(n(rng), n(rng), n(rng)) * 1e-2;
      w.WriteGroundTruth(g);
    }
  }  // destructor closes
  Diagnostics diag;
  const std::vector<GroundTruthState> read =
      ReadAslGroundTruth(dir + "/mav0/state_groundtruth_estimate0/data.csv", &diag);
  EXPECT_EQ(diag.Total(), 0u) << DumpMessages(diag);
  ASSERT_EQ(read.size(), written.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].t_ns, written[i].t_ns);
    EXPECT_EQ(read[i].T_w_b.p, written[i].T_w_b.p);
    // Re-normalising an already unit quaternion may move the last bit.
    EXPECT_LT((read[i].T_w_b.q.coeffs() - written[i].T_w_b.q.coeffs()).norm(), 1e-15);
    EXPECT_EQ(read[i].v_w, written[i].v_w);
    EXPECT_EQ(read[i].b_g, written[i].b_g);
    EXPECT_EQ(read[i].b_a, written[i].b_a);
  }
}

std::size_t CountDataRows(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::size_t n = 0;
  while (std::getline(in, line)) n += (!line.empty() && line[0] != '#') ? 1 : 0;
  return n;
}

TEST(AslDataset, EurocMicroStereo) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string dir = data + "/euroc_micro";
  const std::string mav0 = dir + "/mav0";
  // Frames expected: left rows whose left and right files both exist (counted here directly).
  std::set<std::string> right_rows;
  {
    std::ifstream in(mav0 + "/cam1/data.csv");
    std::string line;
    while (std::getline(in, line)) {
      if (!line.empty() && line[0] != '#') right_rows.insert(line.substr(0, line.find(',')));
    }
  }
  std::size_t both = 0;
  std::size_t right_missing = 0;
  {
    std::ifstream in(mav0 + "/cam0/data.csv");
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      const std::string t = line.substr(0, line.find(','));
      both += (right_rows.count(t) && fs::exists(mav0 + "/cam0/data/" + t + ".png") &&
               fs::exists(mav0 + "/cam1/data/" + t + ".png"))
                  ? 1
                  : 0;
    }
    for (const std::string& t : right_rows) {
      right_missing += fs::exists(mav0 + "/cam1/data/" + t + ".png") ? 0 : 1;
    }
  }
  ASSERT_GT(both, 0u);
  ASSERT_EQ(right_missing, 4u);  // the shared README documents 99 rows for 95 files

  RigConfig rig;
  rig.modules = {StereoModule("cam0", "cam0", "cam1")};
  const auto t0 = std::chrono::steady_clock::now();
  auto source = OpenAslDataset(dir, rig);
  const auto t1 = std::chrono::steady_clock::now();
  const std::vector<Measurement> all = Drain(source.get());
  const auto t2 = std::chrono::steady_clock::now();
  std::printf("euroc_micro: open %.1f ms, stream %zu items in %.1f ms\n",
              std::chrono::duration<double, std::milli>(t1 - t0).count(), all.size(),
              std::chrono::duration<double, std::milli>(t2 - t1).count());

  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("missing_image"), 4u) << DumpMessages(diag);
  EXPECT_EQ(diag.Total(), 4u) << DumpMessages(diag);
  for (int line = 97; line <= 100; ++line) {  // the last four rows of cam1/data.csv
    EXPECT_EQ(CountMessages(diag, "missing_image",
                            {mav0 + "/cam1/data.csv:" + std::to_string(line) + ":", ".png"}),
              1)
        << line << "\n"
        << DumpMessages(diag);
  }
  const std::vector<CameraFrame> frames = Frames(all, 0);
  EXPECT_EQ(frames.size(), both);
  EXPECT_EQ(Imu(all).size(), CountDataRows(mav0 + "/imu0/data.csv"));
  EXPECT_EQ(all.size(), source->SizeHint());
  ExpectStreamOrdered(all);
  for (const CameraFrame& f : frames) {
    ASSERT_EQ(f.image.type(), CV_8UC1);
    ASSERT_EQ(f.image.cols, 752);
    ASSERT_EQ(f.image.rows, 480);
    ASSERT_EQ(f.image_right.size(), f.image.size());
  }
}

// ---- bad inputs -----------------------------------------------------------------------------

std::string Line(const std::string& csv, int line) {
  return csv + ":" + std::to_string(line) + ":";
}

// A mono dataset of `n` frames at 20 Hz plus a little IMU.
RigConfig WriteMono(AslWriter* w, int n) {
  for (int i = 0; i < 3; ++i) {
    ImuSample s;
    s.t_ns = kT0 + i * 5000000LL;
    w->WriteImu(s);
  }
  std::mt19937 rng(1);
  for (int i = 0; i < n; ++i)
    w->WriteImage("cam0", kT0 + i * 50000000LL, RandomImage(&rng, 8, 8, CV_8UC1));
  RigConfig rig;
  rig.modules = {MonoModule("cam0", "cam0")};
  return rig;
}

TEST(AslDatasetBadInput, ListedButMissingImage) {
  const std::string dir = MakeTempDir("asl_bad_missing");
  AslWriter w(dir);
  const RigConfig rig = WriteMono(&w, 3);
  w.ListImage("cam0", kT0 + 500000000LL);  // line 5 of data.csv
  w.Close();
  auto source = OpenAslDataset(dir, rig);
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("missing_image"), 1u);
  EXPECT_EQ(diag.Total(), 1u) << DumpMessages(diag);
  const std::string csv = dir + "/mav0/cam0/data.csv";
  EXPECT_EQ(CountMessages(diag, "missing_image",
                          {Line(csv, 5), std::to_string(kT0 + 500000000LL) + ".png"}),
            1)
      << DumpMessages(diag);
  EXPECT_EQ(Frames(all, 0).size(), 3u);
}

TEST(AslDatasetBadInput, CorruptPngIsSkippedWhenStreamed) {
  const std::string dir = MakeTempDir("asl_bad_corrupt");
  AslWriter w(dir);
  const RigConfig rig = WriteMono(&w, 3);
  w.Close();
  const std::string png = dir + "/mav0/cam0/data/" + std::to_string(kT0 + 50000000LL) + ".png";
  WriteText(png, "\x89PNG garbage, not an image");
  auto source = OpenAslDataset(dir, rig);
  EXPECT_EQ(source->diagnostics().Total(), 0u);  // found lazily, not at open
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("corrupt_image"), 1u);
  EXPECT_EQ(diag.Total(), 1u) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "corrupt_image", {png, Line(dir + "/mav0/cam0/data.csv", 3)}), 1)
      << DumpMessages(diag);
  const std::vector<CameraFrame> frames = Frames(all, 0);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].t_ns, kT0);
  EXPECT_EQ(frames[1].t_ns, kT0 + 100000000LL);
}

TEST(AslDatasetBadInput, DepthImageOfWrongTypeIsSkipped) {
  const std::string dir = MakeTempDir("asl_bad_depth_type");
  std::mt19937 rng(5);
  {
    AslWriter w(dir);
    w.WriteImu(ImuSample{});
    for (int i = 0; i < 3; ++i) {
      const std::int64_t t = kT0 + i * 100000000LL;
      w.WriteImage("rgb0", t, RandomImage(&rng, 8, 8, CV_8UC3));
      // Frame 1's depth is 8-bit instead of 16-bit.
      w.WriteImage("depth0", t, RandomImage(&rng, 8, 8, i == 1 ? CV_8UC1 : CV_16UC1));
    }
  }
  RigConfig rig;
  rig.modules = {RgbdModule("rgbd", "rgb0", "depth0")};
  auto source = OpenAslDataset(dir, rig);
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("wrong_image_type"), 1u);
  EXPECT_EQ(diag.Total(), 1u) << DumpMessages(diag);
  const std::string png = dir + "/mav0/depth0/data/" + std::to_string(kT0 + 100000000LL) + ".png";
  EXPECT_EQ(CountMessages(diag, "wrong_image_type",
                          {png, Line(dir + "/mav0/depth0/data.csv", 3), "CV_16UC1"}),
            1)
      << DumpMessages(diag);
  const std::vector<CameraFrame> frames = Frames(all, 0);
  ASSERT_EQ(frames.size(), 2u);
  for (const CameraFrame& f : frames) EXPECT_EQ(f.depth.type(), CV_16UC1);
}

TEST(AslDatasetBadInput, StereoPartnerListedButMissing) {
  const std::string dir = MakeTempDir("asl_bad_stereo_missing");
  std::mt19937 rng(6);
  {
    AslWriter w(dir);
    w.WriteImu(ImuSample{});
    for (int i = 0; i < 3; ++i) {
      const std::int64_t t = kT0 + i * 50000000LL;
      w.WriteImage("cam0", t, RandomImage(&rng, 8, 8, CV_8UC1));
      if (i == 1) {
        w.ListImage("cam1", t);
      } else {
        w.WriteImage("cam1", t, RandomImage(&rng, 8, 8, CV_8UC1));
      }
    }
  }
  RigConfig rig;
  rig.modules = {StereoModule("s", "cam0", "cam1")};
  auto source = OpenAslDataset(dir, rig);
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("missing_image"), 1u);
  EXPECT_EQ(diag.Count("unmatched_stereo"), 1u);
  EXPECT_EQ(diag.Total(), 2u) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "missing_image", {Line(dir + "/mav0/cam1/data.csv", 3)}), 1)
      << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "unmatched_stereo", {Line(dir + "/mav0/cam0/data.csv", 3)}), 1)
      << DumpMessages(diag);
  const std::vector<CameraFrame> frames = Frames(all, 0);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[1].t_ns, kT0 + 100000000LL);
}

TEST(AslDatasetBadInput, StereoPartnersNotListed) {
  const std::string dir = MakeTempDir("asl_bad_stereo_unlisted");
  std::mt19937 rng(8);
  {
    AslWriter w(dir);
    w.WriteImu(ImuSample{});
    // Left at 0, 1, 2; right at 0, 2, 3 (ticks of 50 ms): left 1 and right 3 are unpaired.
    for (int i : {0, 1, 2})
      w.WriteImage("cam0", kT0 + i * 50000000LL, RandomImage(&rng, 8, 8, CV_8UC1));
    for (int i : {0, 2, 3})
      w.WriteImage("cam1", kT0 + i * 50000000LL, RandomImage(&rng, 8, 8, CV_8UC1));
  }
  RigConfig rig;
  rig.modules = {StereoModule("s", "cam0", "cam1")};
  auto source = OpenAslDataset(dir, rig);
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("unmatched_stereo"), 2u);
  EXPECT_EQ(diag.Total(), 2u) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "unmatched_stereo", {Line(dir + "/mav0/cam0/data.csv", 3)}), 1)
      << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "unmatched_stereo", {Line(dir + "/mav0/cam1/data.csv", 4)}), 1)
      << DumpMessages(diag);
  const std::vector<CameraFrame> frames = Frames(all, 0);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].t_ns, kT0);
  EXPECT_EQ(frames[1].t_ns, kT0 + 100000000LL);
}

TEST(AslDatasetBadInput, RgbdColourWithoutDepth) {
  const std::string dir = MakeTempDir("asl_bad_rgbd_unmatched");
  std::mt19937 rng(9);
  {
    AslWriter w(dir);
    w.WriteImu(ImuSample{});
    for (int i = 0; i < 3; ++i) {
      const std::int64_t t = kT0 + i * 100000000LL;
      w.WriteImage("rgb0", t, RandomImage(&rng, 8, 8, CV_8UC3));
      if (i != 2) w.WriteImage("depth0", t, RandomImage(&rng, 8, 8, CV_16UC1));
    }
  }
  RigConfig rig;
  rig.modules = {RgbdModule("rgbd", "rgb0", "depth0")};
  auto source = OpenAslDataset(dir, rig);
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("unmatched_depth"), 1u);
  EXPECT_EQ(diag.Total(), 1u) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "unmatched_depth", {Line(dir + "/mav0/rgb0/data.csv", 4)}), 1)
      << DumpMessages(diag);
  EXPECT_EQ(Frames(all, 0).size(), 2u);
}

TEST(AslDatasetBadInput, NonMonotonicImageStamp) {
  const std::string dir = MakeTempDir("asl_bad_image_time");
  std::mt19937 rng(10);
  {
    AslWriter w(dir);
    w.WriteImu(ImuSample{});
    for (std::int64_t dt : {0LL, 100000000LL, 50000000LL, 150000000LL}) {
      w.WriteImage("cam0", kT0 + dt, RandomImage(&rng, 8, 8, CV_8UC1));
    }
  }
  RigConfig rig;
  rig.modules = {MonoModule("m", "cam0")};
  auto source = OpenAslDataset(dir, rig);
  const std::vector<Measurement> all = Drain(source.get());
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("non_monotonic_time"), 1u);
  EXPECT_EQ(diag.Total(), 1u) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "non_monotonic_time", {Line(dir + "/mav0/cam0/data.csv", 4)}), 1)
      << DumpMessages(diag);
  EXPECT_EQ(Frames(all, 0).size(), 3u);
  ExpectStreamOrdered(all);
}

TEST(AslDatasetBadInput, BadImuRowsReachSourceDiagnostics) {
  const std::string dir = MakeTempDir("asl_bad_imu_rows");
  {
    AslWriter w(dir);
    WriteMono(&w, 1);
  }
  const std::string csv = dir + "/mav0/imu0/data.csv";
  std::string text = testing::ReadText(csv);
  text += std::to_string(kT0 + 20000000LL) + ",nan,0,0,0,0,0\n";   // line 5
  text += std::to_string(kT0 + 25000000LL) + ",0,0,inf,0,0,0\n";   // line 6
  text += std::to_string(kT0 + 30000000LL) + ",0,0,0,0\n";         // line 7
  text += std::to_string(kT0 + 35000000LL) + ",0,zero,0,0,0,0\n";  // line 8
  text += std::to_string(kT0) + ",0,0,0,0,0,0\n";                  // line 9
  WriteText(csv, text);
  RigConfig rig;
  rig.modules = {MonoModule("cam0", "cam0")};
  auto source = OpenAslDataset(dir, rig);
  const Diagnostics& diag = source->diagnostics();
  EXPECT_EQ(diag.Count("non_finite"), 2u);
  EXPECT_EQ(diag.Count("truncated_row"), 1u);
  EXPECT_EQ(diag.Count("bad_number"), 1u);
  EXPECT_EQ(diag.Count("non_monotonic_time"), 1u);
  EXPECT_EQ(diag.Total(), 5u) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "non_finite", {Line(csv, 5)}), 1) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "non_finite", {Line(csv, 6)}), 1) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "truncated_row", {Line(csv, 7)}), 1) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "bad_number", {Line(csv, 8)}), 1) << DumpMessages(diag);
  EXPECT_EQ(CountMessages(diag, "non_monotonic_time", {Line(csv, 9)}), 1) << DumpMessages(diag);
  EXPECT_EQ(Imu(Drain(source.get())).size(), 3u);
}

// Expects OpenAslDataset to throw an Error whose message contains `needle`.
void ExpectOpenError(const std::string& dir, const RigConfig& rig, const std::string& needle) {
  try {
    OpenAslDataset(dir, rig);
    ADD_FAILURE() << "no error; expected one naming " << needle;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(AslDatasetBadInput, MissingMav0Folder) {
  const std::string dir = MakeTempDir("asl_bad_no_mav0");
  RigConfig rig;
  rig.modules = {MonoModule("cam0", "cam0")};
  ExpectOpenError(dir, rig, (fs::path(dir) / "mav0").string());
}

TEST(AslDatasetBadInput, MissingModuleFolder) {
  const std::string dir = MakeTempDir("asl_bad_no_module");
  {
    AslWriter w(dir);
    WriteMono(&w, 2);
  }
  RigConfig rig;
  rig.modules = {MonoModule("cam0", "cam0"), StereoModule("s", "cam0", "cam7")};
  ExpectOpenError(dir, rig, (fs::path(dir) / "mav0" / "cam7").string());
  rig.modules = {MonoModule("cam0", "cam5")};
  ExpectOpenError(dir, rig, (fs::path(dir) / "mav0" / "cam5").string());
}

TEST(AslDatasetBadInput, MissingImageDataFolderOrList) {
  const std::string dir = MakeTempDir("asl_bad_no_data_dir");
  {
    AslWriter w(dir);
    WriteMono(&w, 2);
  }
  RigConfig rig;
  rig.modules = {MonoModule("cam0", "cam0")};
  fs::remove(fs::path(dir) / "mav0" / "cam0" / "data.csv");
  ExpectOpenError(dir, rig, (fs::path(dir) / "mav0" / "cam0" / "data.csv").string());
  fs::remove_all(fs::path(dir) / "mav0" / "cam0" / "data");
  ExpectOpenError(dir, rig, (fs::path(dir) / "mav0" / "cam0" / "data").string());
}

TEST(AslDatasetBadInput, MissingImuCsv) {
  const std::string dir = MakeTempDir("asl_bad_no_imu");
  {
    AslWriter w(dir);
    WriteMono(&w, 2);
  }
  RigConfig rig;
  rig.modules = {MonoModule("cam0", "cam0")};
  const fs::path imu_csv = fs::path(dir) / "mav0" / "imu0" / "data.csv";
  fs::remove(imu_csv);
  ExpectOpenError(dir, rig, imu_csv.string());
  rig.imu.folder = "imu1";
  ExpectOpenError(dir, rig, (fs::path(dir) / "mav0" / "imu1").string());
}

TEST(AslDatasetBadInput, ModuleWithoutPartnerFolder) {
  const std::string dir = MakeTempDir("asl_bad_no_partner");
  {
    AslWriter w(dir);
    WriteMono(&w, 2);
  }
  RigConfig rig;
  rig.modules = {StereoModule("front", "cam0", "")};
  ExpectOpenError(dir, rig, "folder_right");
  rig.modules = {RgbdModule("down", "cam0", "")};
  ExpectOpenError(dir, rig, "depth_folder");
}

}  // namespace
}  // namespace vinsm
