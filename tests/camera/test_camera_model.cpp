#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "camera_test_util.h"
#include "vinsm/camera/equidistant.h"
#include "vinsm/camera/pinhole_radtan.h"
#include "vinsm/core/error.h"

namespace vinsm {
namespace {

using testing::IsProjected;
using testing::JacobianNear;
using testing::NumericProjectJacobian;

CameraIntrinsics Valid(const std::string& model, std::vector<double> distortion) {
  CameraIntrinsics in;
  in.model = model;
  in.width = 640;
  in.height = 480;
  in.fx = 400.0;
  in.fy = 401.0;
  in.cx = 320.5;
  in.cy = 239.5;
  in.distortion = std::move(distortion);
  return in;
}

std::vector<CameraIntrinsics> SweepCases() {
  return {Valid("pinhole", {-0.28, 0.074, 2e-4, 2e-5}),
          Valid("pinhole", {-0.5, 0.0, 0.0, 0.0}),
          Valid("pinhole", {-0.3, 0.1, 1e-3, -5e-4, -0.02}),
          Valid("pinhole", {}),
          Valid("fisheye", {0.0035, 7e-4, -2e-3, 2e-4}),
          Valid("fisheye", {-0.1, 0.0, 0.0, 0.0}),
          Valid("fisheye", {})};
}

TEST(CameraModel, ToStringNamesEveryStatus) {
  EXPECT_STREQ(ToString(ProjectionStatus::kOk), "ok");
  EXPECT_STREQ(ToString(ProjectionStatus::kBehindCamera), "behind_camera");
  EXPECT_STREQ(ToString(ProjectionStatus::kOutsideFov), "outside_fov");
  EXPECT_STREQ(ToString(ProjectionStatus::kOutsideImage), "outside_image");
}

TEST(CameraModel, FactoryResolvesNamesAndAliases) {
  for (const char* name : {"pinhole-radtan", "pinhole"}) {
    for (std::vector<double> d : {std::vector<double>{}, std::vector<double>{0.1, 0.01, 0, 0},
                                  std::vector<double>{0.1, 0.01, 0, 0, 1e-3}}) {
      const auto cam = MakeCameraModel(Valid(name, d), "test");
      EXPECT_NE(dynamic_cast<const PinholeRadtanCamera*>(cam.get()), nullptr) << name;
      EXPECT_EQ(cam->intrinsics().model, "pinhole-radtan");
      EXPECT_EQ(cam->intrinsics().distortion, d);
    }
  }
  for (const char* name : {"equidistant", "fisheye", "kannala-brandt"}) {
    const auto cam = MakeCameraModel(Valid(name, {0.01, 0, 0, 0}), "test");
    EXPECT_NE(dynamic_cast<const EquidistantCamera*>(cam.get()), nullptr) << name;
    EXPECT_EQ(cam->intrinsics().model, "equidistant");
  }
  const auto cam = MakeCameraModel(Valid("pinhole", {}));
  EXPECT_EQ(cam->width(), 640);
  EXPECT_EQ(cam->height(), 480);
  EXPECT_DOUBLE_EQ(cam->MeanFocal(), 400.5);
}

TEST(CameraModel, FactoryRejectsBadIntrinsicsNamingWhere) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    std::string name;
    CameraIntrinsics in;
    std::string field;  // expected in the message
  };
  std::vector<Case> cases;
  const auto add = [&](const std::string& name, const std::string& field, auto edit) {
    CameraIntrinsics in = Valid("pinhole-radtan", {0.1, 0.01, 0.0, 0.0});
    edit(in);
    cases.push_back({name, in, field});
  };
  add("unknown model", "model", [](CameraIntrinsics& c) { c.model = "omni"; });
  add("empty model", "model", [](CameraIntrinsics& c) { c.model = ""; });
  add("3 radtan coeffs", "distortion", [](CameraIntrinsics& c) { c.distortion = {1, 2, 3}; });
  add("6 radtan coeffs", "distortion", [](CameraIntrinsics& c) { c.distortion.resize(6, 0.0); });
  add("1 radtan coeff", "distortion", [](CameraIntrinsics& c) { c.distortion = {0.1}; });
  add("5 fisheye coeffs", "distortion", [](CameraIntrinsics& c) {
    c.model = "fisheye";
    c.distortion = {0, 0, 0, 0, 0};
  });
  add("3 fisheye coeffs", "distortion", [](CameraIntrinsics& c) {
    c.model = "equidistant";
    c.distortion = {0, 0, 0};
  });
  add("zero fx", "fx", [](CameraIntrinsics& c) { c.fx = 0.0; });
  add("negative fy", "fy", [](CameraIntrinsics& c) { c.fy = -400.0; });
  add("zero width", "width", [](CameraIntrinsics& c) { c.width = 0; });
  add("negative height", "height", [](CameraIntrinsics& c) { c.height = -480; });
  add("nan fx", "fx", [&](CameraIntrinsics& c) { c.fx = nan; });
  add("inf cx", "cx", [&](CameraIntrinsics& c) { c.cx = inf; });
  add("nan cy", "cy", [&](CameraIntrinsics& c) { c.cy = nan; });
  add("nan distortion", "distortion[2]", [&](CameraIntrinsics& c) { c.distortion[2] = nan; });
  add("inf fisheye distortion", "distortion[3]", [&](CameraIntrinsics& c) {
    c.model = "kannala-brandt";
    c.distortion = {0, 0, 0, -inf};
  });
  const std::string where = "rig.yaml: modules[2].cam1";
  for (const auto& c : cases) {
    try {
      MakeCameraModel(c.in, where);
      ADD_FAILURE() << c.name << ": no exception";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(where + ": ", 0), 0u) << c.name << ": " << msg;
      EXPECT_NE(msg.find(c.field), std::string::npos) << c.name << ": " << msg;
    }
    EXPECT_THROW(ValidateCameraIntrinsics(c.in, where), Error) << c.name;
  }
  // The concrete constructors validate too, including the model family and the angle cap.
  EXPECT_THROW(PinholeRadtanCamera(Valid("fisheye", {}), where), Error);
  EXPECT_THROW(EquidistantCamera(Valid("pinhole", {}), where), Error);
  EXPECT_THROW(EquidistantCamera(Valid("fisheye", {}), where, 0.0), Error);
  EXPECT_THROW(EquidistantCamera(Valid("fisheye", {}), where, 3.5), Error);
  EXPECT_NO_THROW(ValidateCameraIntrinsics(Valid("fisheye", {0, 0, 0, 0}), where));
}

TEST(CameraModel, NoInvalidPixelReportedAsProjected) {
  // Points in every direction, from 1e-8 m to 1e4 m: kOk/kOutsideImage always carry a finite
  // pixel (inside / outside the image as claimed) and Jacobian; other statuses give NaN.
  std::mt19937 rng(53);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> log_range(-8.0, 4.0);
  for (const auto& in : SweepCases()) {
    const auto cam = MakeCameraModel(in, "sweep");
    int counts[4] = {0, 0, 0, 0};
    for (int i = 0; i < 20000; ++i) {
      const Eigen::Vector3d p =
          Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized() * std::pow(10.0, log_range(rng));
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J;
      const ProjectionStatus s = cam->Project(p, &uv, &J);
      ++counts[static_cast<int>(s)];
      if (IsProjected(s)) {
        ASSERT_TRUE(uv.allFinite()) << p.transpose();
        ASSERT_TRUE(J.allFinite()) << p.transpose();
        EXPECT_EQ(cam->IsInImage(uv), s == ProjectionStatus::kOk);
      } else {
        EXPECT_FALSE(uv.allFinite()) << ToString(s);
      }
    }
    EXPECT_GT(counts[static_cast<int>(ProjectionStatus::kOk)], 100) << in.model;
    EXPECT_GT(counts[static_cast<int>(ProjectionStatus::kOutsideImage)] +
                  counts[static_cast<int>(ProjectionStatus::kOutsideFov)] +
                  counts[static_cast<int>(ProjectionStatus::kBehindCamera)],
              1000)
        << in.model;
  }
}

TEST(CameraModel, CloneBehavesIdentically) {
  std::mt19937 rng(59);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  for (const auto& in : SweepCases()) {
    const auto cam = MakeCameraModel(in);
    const auto copy = cam->Clone();
    ASSERT_NE(copy.get(), cam.get());
    EXPECT_EQ(copy->intrinsics().model, cam->intrinsics().model);
    EXPECT_EQ(copy->intrinsics().distortion, cam->intrinsics().distortion);
    for (int i = 0; i < 100; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), 1.0);
      Eigen::Vector2d a, b;
      Eigen::Matrix<double, 2, 3> Ja, Jb;
      ASSERT_EQ(cam->Project(p, &a, &Ja), copy->Project(p, &b, &Jb));
      if (a.allFinite()) {
        EXPECT_EQ(a, b);
        EXPECT_EQ(Ja, Jb);
        EXPECT_TRUE(JacobianNear(Ja, NumericProjectJacobian(*copy, p), 1e-6));
      }
    }
  }
}

TEST(CameraModel, BatchMatchesSingleAndReusesBuffers) {
  std::mt19937 rng(61);
  std::uniform_real_distribution<float> u(-100.0f, 740.0f), v(-100.0f, 580.0f);
  std::vector<cv::Point2f> pixels;
  for (int i = 0; i < 500; ++i) pixels.emplace_back(u(rng), v(rng));
  pixels.emplace_back(std::numeric_limits<float>::quiet_NaN(), 3.0f);
  std::vector<Eigen::Vector2d> xy;
  std::vector<std::uint8_t> ok;
  for (const auto& in : SweepCases()) {
    const auto cam = MakeCameraModel(in);
    cam->UnprojectToNormalizedBatch(pixels, &xy, &ok);
    ASSERT_EQ(xy.size(), pixels.size());
    ASSERT_EQ(ok.size(), pixels.size());
    const Eigen::Vector2d* data = xy.data();
    int good = 0;
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      Eigen::Vector2d single;
      const bool s = cam->UnprojectToNormalized({pixels[i].x, pixels[i].y}, &single);
      ASSERT_EQ(s, ok[i] != 0) << i;
      if (s) {
        EXPECT_EQ(single, xy[i]);
        ++good;
      } else {
        EXPECT_FALSE(xy[i].allFinite());
      }
    }
    EXPECT_EQ(ok.back(), 0);
    EXPECT_GT(good, 100);
    cam->UnprojectToNormalizedBatch(pixels, &xy, &ok);
    EXPECT_EQ(xy.data(), data);
  }
}

}  // namespace
}  // namespace vinsm
