// AslWriter: EuRoC headers, determinism, PNG options, rejected inputs.

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io_test_util.h"
#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;
using testing::MakeTempDir;
using testing::ReadText;

std::string FirstLine(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return line;
}

// A smooth image (compressible) with some noise.
cv::Mat TestImage(std::mt19937* rng, int type) {
  cv::Mat m(48, 64, type);
  std::uniform_int_distribution<int> noise(0, 3);
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c) {
      const int v = (r * 3 + c * 2) % 200 + noise(*rng);
      if (type == CV_16UC1) {
        m.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(v * 100);
      } else if (type == CV_8UC3) {
        m.at<cv::Vec3b>(r, c) =
            cv::Vec3b(static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(255 - v),
                      static_cast<std::uint8_t>(v / 2));
      } else {
        m.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(v);
      }
    }
  }
  return m;
}

void WriteSample(const std::string& dir, int png_compression) {
  AslWriterOptions options;
  options.png_compression = png_compression;
  AslWriter w(dir, options);
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 40; ++i) {
    ImuSample s;
    s.t_ns = 1000000000LL + i * 5000000LL;
    s.gyro = Eigen::Vector3d(n(rng), n(rng), n(rng));
    s.accel = Eigen::Vector3d(n(rng), n(rng), n(rng) + 9.81);
    w.WriteImu(s);
    GroundTruthState g;
    g.t_ns = s.t_ns;
    g.T_w_b = Pose3(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)),
                    Eigen::Vector3d(n(rng), n(rng), n(rng)));
    w.WriteGroundTruth(g);
  }
  for (int i = 0; i < 4; ++i) {
    const std::int64_t t = 1000000000LL + i * 50000000LL;
    w.WriteImage("cam0", t, TestImage(&rng, CV_8UC1));
    w.WriteImage("rgb0", t, TestImage(&rng, CV_8UC3));
    w.WriteImage("depth0", t, TestImage(&rng, CV_16UC1));
  }
  w.ListImage("cam0", 2000000000LL);
  w.Close();
}

std::vector<fs::path> FilesUnder(const fs::path& root) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), root));
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(AslWriter, WritesEurocHeadersAndRows) {
  const std::string dir = MakeTempDir("asl_writer_headers");
  WriteSample(dir, 1);
  const std::string mav0 = dir + "/mav0";
  EXPECT_EQ(FirstLine(mav0 + "/imu0/data.csv"),
            "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
            "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]");
  EXPECT_EQ(FirstLine(mav0 + "/cam0/data.csv"), "#timestamp [ns],filename");
  EXPECT_EQ(FirstLine(mav0 + "/state_groundtruth_estimate0/data.csv"),
            "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], "
            "q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], "
            "b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], "
            "b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]");
  const std::string cams = ReadText(mav0 + "/cam0/data.csv");
  EXPECT_NE(cams.find("\n1000000000,1000000000.png\n"), std::string::npos) << cams;
  EXPECT_NE(cams.find("\n2000000000,2000000000.png\n"), std::string::npos) << cams;
  EXPECT_TRUE(fs::exists(mav0 + "/cam0/data/1050000000.png"));
  EXPECT_FALSE(fs::exists(mav0 + "/cam0/data/2000000000.png"));  // listed only
  EXPECT_EQ(cv::imread(mav0 + "/depth0/data/1000000000.png", cv::IMREAD_UNCHANGED).type(),
            CV_16UC1);
}

TEST(AslWriter, HeadersMatchRealEurocFiles) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string dir = MakeTempDir("asl_writer_real_headers");
  WriteSample(dir, 1);
  EXPECT_EQ(FirstLine(dir + "/mav0/imu0/data.csv"),
            FirstLine(data + "/euroc_micro/mav0/imu0/data.csv"));
  EXPECT_EQ(FirstLine(dir + "/mav0/cam0/data.csv"),
            FirstLine(data + "/euroc_micro/mav0/cam0/data.csv"));
  EXPECT_EQ(
      FirstLine(dir + "/mav0/state_groundtruth_estimate0/data.csv"),
      FirstLine(data + "/euroc_motion/V1_02_medium/mav0/state_groundtruth_estimate0/data.csv"));
}

TEST(AslWriter, OutputIsByteIdenticalAcrossRuns) {
  const std::string a = MakeTempDir("asl_writer_det_a");
  const std::string b = MakeTempDir("asl_writer_det_b");
  WriteSample(a, 1);
  WriteSample(b, 1);
  const std::vector<fs::path> files = FilesUnder(a);
  ASSERT_EQ(files, FilesUnder(b));
  ASSERT_EQ(files.size(), 5u + 12u);  // 5 data.csv + 12 PNGs
  for (const fs::path& f : files) {
    EXPECT_EQ(ReadText((fs::path(a) / f).string()), ReadText((fs::path(b) / f).string()))
        << f.string();
  }
}

TEST(AslWriter, PngCompressionLevelChangesSizeNotPixels) {
  const std::string fast = MakeTempDir("asl_writer_png1");
  const std::string small = MakeTempDir("asl_writer_png9");
  WriteSample(fast, 1);
  WriteSample(small, 9);
  std::uintmax_t fast_bytes = 0;
  std::uintmax_t small_bytes = 0;
  for (const fs::path& f : FilesUnder(fast)) {
    if (f.extension() != ".png") continue;
    fast_bytes += fs::file_size(fs::path(fast) / f);
    small_bytes += fs::file_size(fs::path(small) / f);
    const cv::Mat x = cv::imread((fs::path(fast) / f).string(), cv::IMREAD_UNCHANGED);
    const cv::Mat y = cv::imread((fs::path(small) / f).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(x.type(), y.type());
    EXPECT_EQ(cv::norm(x, y, cv::NORM_INF), 0.0) << f.string();
  }
  std::printf("PNG bytes: level 1 %ju, level 9 %ju\n", fast_bytes, small_bytes);
  EXPECT_LT(small_bytes, fast_bytes);
}

TEST(AslWriter, RejectsBadOptionsAndImages) {
  const std::string dir = MakeTempDir("asl_writer_reject");
  AslWriterOptions options;
  options.png_compression = 10;
  EXPECT_THROW(AslWriter(dir, options), Error);
  AslWriter w(dir);
  EXPECT_THROW(w.WriteImage("cam0", 1, cv::Mat(4, 4, CV_32FC1, cv::Scalar(1.0))), Error);
  EXPECT_THROW(w.WriteImage("cam0", 1, cv::Mat()), Error);
}

TEST(AslWriter, UnwritableFolderThrowsNamingIt) {
  const std::string dir = MakeTempDir("asl_writer_unwritable");
  testing::WriteText(dir + "/file", "x");  // a file where a folder should go
  try {
    AslWriter w(dir + "/file/sub");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/file/sub/mav0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vinsm
