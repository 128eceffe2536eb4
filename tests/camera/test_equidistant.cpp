#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "camera_test_util.h"
#include "vinsm/camera/equidistant.h"

namespace vinsm {
namespace {

using testing::IsProjected;
using testing::JacobianNear;
using testing::kPi;
using testing::NumericProjectJacobian;
using testing::RayAtAngle;

CameraIntrinsics Fisheye(std::vector<double> k) {
  // TUM-VI cam0 (512 x 512, equidistant).
  CameraIntrinsics in;
  in.model = "equidistant";
  in.width = 512;
  in.height = 512;
  in.fx = 190.97847715128717;
  in.fy = 190.9733070521226;
  in.cx = 254.93170605935475;
  in.cy = 256.8974428996504;
  in.distortion = std::move(k);
  return in;
}

CameraIntrinsics TumVi() {
  return Fisheye({0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202,
                  0.00020293673591811182});
}
// theta (1 - 0.1 theta^2) stops increasing at theta = 1 / sqrt(0.3) (104.6 deg).
CameraIntrinsics Folding() { return Fisheye({-0.1, 0.0, 0.0, 0.0}); }
// All four terms, folding at some angle found numerically below.
CameraIntrinsics Folding4() { return Fisheye({-0.02, 0.01, -0.01, 0.001}); }

std::vector<CameraIntrinsics> AllCases() {
  return {TumVi(), Folding(), Folding4(), Fisheye({}), Fisheye({0.05, -0.01, 0.002, -1e-4})};
}

double ThetaD(const std::vector<double>& k, double t) {
  double s = 1.0;
  for (std::size_t i = 0; i < k.size(); ++i) s += k[i] * std::pow(t, 2.0 * (i + 1));
  return t * s;
}

// Random points at incidence angles up to `theta_max` and distances 0.2 .. 20 m.
std::vector<Eigen::Vector3d> RandomPoints(double theta_max, int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) {
    // Uniform on the sphere cap: cos(theta) uniform.
    const double theta = std::acos(1.0 - unit(rng) * (1.0 - std::cos(theta_max)));
    points.push_back(RayAtAngle(theta, rng) * 0.2 * std::pow(100.0, unit(rng)));
  }
  return points;
}

TEST(Equidistant, MatchesOpenCvFisheye) {
  std::mt19937 rng(23);
  for (const auto& in : AllCases()) {
    const EquidistantCamera cam(in);
    // cv::fisheye uses atan(|xy| / z), i.e. only points in front of the camera.
    const std::vector<Eigen::Vector3d> points =
        RandomPoints(std::min(0.97 * cam.max_theta(), 1.5), 2000, rng);
    std::vector<cv::Point3d> object;
    for (const auto& p : points) object.emplace_back(p.x(), p.y(), p.z());
    const cv::Matx33d K(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
    cv::Vec4d D(0, 0, 0, 0);
    for (std::size_t i = 0; i < in.distortion.size(); ++i)
      D[static_cast<int>(i)] = in.distortion[i];
    std::vector<cv::Point2d> image;
    cv::fisheye::projectPoints(object, image, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D);
    double max_err = 0.0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      Eigen::Vector2d uv;
      const ProjectionStatus s = cam.Project(points[i], &uv);
      ASSERT_TRUE(IsProjected(s)) << ToString(s);
      max_err = std::max(max_err, (uv - Eigen::Vector2d(image[i].x, image[i].y)).norm());
    }
    EXPECT_LT(max_err, 1e-6);
  }
}

TEST(Equidistant, MaxThetaIsFoldOrCap) {
  const EquidistantCamera tum(TumVi());
  EXPECT_FALSE(tum.fov_limited_by_distortion());
  EXPECT_DOUBLE_EQ(tum.max_theta(), EquidistantCamera::kDefaultMaxTheta);
  EXPECT_DOUBLE_EQ(EquidistantCamera(TumVi(), "", 2.0).max_theta(), 2.0);

  const EquidistantCamera fold(Folding());
  EXPECT_TRUE(fold.fov_limited_by_distortion());
  EXPECT_NEAR(fold.max_theta(), 1.0 / std::sqrt(0.3), 1e-12);
  // A cap below the fold wins.
  EXPECT_FALSE(EquidistantCamera(Folding(), "", 1.5).fov_limited_by_distortion());

  const EquidistantCamera fold4(Folding4());
  ASSERT_TRUE(fold4.fov_limited_by_distortion());
  const double t = fold4.max_theta();
  const auto& k = Folding4().distortion;
  const double h = 1e-5;
  EXPECT_GT(ThetaD(k, t - h), ThetaD(k, t - 2 * h));
  EXPECT_LT(ThetaD(k, t + 2 * h), ThetaD(k, t + h));
  for (double a = 0.0; a < t - h; a += 1e-3) EXPECT_GT(ThetaD(k, a + 1e-3), ThetaD(k, a)) << a;
}

TEST(Equidistant, StatusBeyondValidAngles) {
  Eigen::Vector2d uv;
  std::mt19937 rng(2);
  const EquidistantCamera tum(TumVi());
  // Points behind the image plane are fine for a fisheye ...
  EXPECT_TRUE(IsProjected(tum.Project(RayAtAngle(2.0, rng), &uv)));
  EXPECT_TRUE(uv.allFinite());
  EXPECT_TRUE(IsProjected(tum.Project(RayAtAngle(0.999 * tum.max_theta(), rng), &uv)));
  // ... up to the cap.
  EXPECT_EQ(tum.Project(RayAtAngle(1.001 * tum.max_theta(), rng), &uv),
            ProjectionStatus::kBehindCamera);
  EXPECT_FALSE(uv.allFinite());
  EXPECT_EQ(tum.Project(Eigen::Vector3d(0, 0, -1), &uv), ProjectionStatus::kBehindCamera);
  EXPECT_EQ(tum.Project(Eigen::Vector3d(0, 0, 0), &uv), ProjectionStatus::kBehindCamera);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(tum.Project(Eigen::Vector3d(nan, 0, 1), &uv), ProjectionStatus::kBehindCamera);

  const EquidistantCamera fold(Folding());
  EXPECT_TRUE(IsProjected(fold.Project(RayAtAngle(0.999 * fold.max_theta(), rng), &uv)));
  EXPECT_EQ(fold.Project(RayAtAngle(1.001 * fold.max_theta(), rng), &uv),
            ProjectionStatus::kOutsideFov);
  EXPECT_EQ(fold.Project(Eigen::Vector3d(0, 0, -1), &uv), ProjectionStatus::kOutsideFov);
  EXPECT_FALSE(uv.allFinite());

  // Pixels beyond the image of the fold circle have no preimage.
  const double rd_max = ThetaD(Folding().distortion, fold.max_theta());
  const auto& in = fold.intrinsics();
  Eigen::Vector3d f;
  EXPECT_FALSE(fold.Unproject({in.cx, in.cy + 1.01 * rd_max * in.fy}, &f));
  EXPECT_TRUE(fold.Unproject({in.cx, in.cy + 0.99 * rd_max * in.fy}, &f));
}

TEST(Equidistant, OutsideImageKeepsPixel) {
  const EquidistantCamera cam(TumVi());
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  // 90 deg off axis: radius ~ 1.58 * fx = 302 px > 256 px.
  ASSERT_EQ(cam.Project(Eigen::Vector3d(1.0, 0.0, 0.0), &uv, &J), ProjectionStatus::kOutsideImage);
  EXPECT_GT(uv.x(), cam.width() - 0.5);
  EXPECT_TRUE(J.allFinite());
  ASSERT_EQ(cam.Project(Eigen::Vector3d(0.1, 0.1, 1.0), &uv), ProjectionStatus::kOk);
}

TEST(Equidistant, JacobianMatchesNumeric) {
  std::mt19937 rng(31);
  for (const auto& in : AllCases()) {
    const EquidistantCamera cam(in);
    for (const Eigen::Vector3d& p : RandomPoints(0.97 * cam.max_theta(), 400, rng)) {
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J;
      ASSERT_TRUE(IsProjected(cam.Project(p, &uv, &J)));
      EXPECT_TRUE(JacobianNear(J, NumericProjectJacobian(cam, p), 1e-6)) << p.transpose();
    }
  }
}

TEST(Equidistant, JacobianRobustAtOpticalAxis) {
  std::mt19937 rng(37);
  for (const auto& in : AllCases()) {
    const EquidistantCamera cam(in);
    for (double theta : {0.0, 1e-12, 1e-9, 0.99e-7, 1.01e-7, 1e-6, 1e-4, 1e-2}) {
      const Eigen::Vector3d p = 2.5 * RayAtAngle(theta, rng);
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J;
      ASSERT_EQ(cam.Project(p, &uv, &J), ProjectionStatus::kOk);
      EXPECT_TRUE(uv.allFinite());
      EXPECT_TRUE(JacobianNear(J, NumericProjectJacobian(cam, p), 1e-6)) << theta;
    }
  }
}

TEST(Equidistant, JacobianCheckRejectsWrongJacobians) {
  const EquidistantCamera cam(TumVi());
  const Eigen::Vector3d p(0.9, -0.4, 0.6);
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  ASSERT_EQ(cam.Project(p, &uv, &J), ProjectionStatus::kOk);
  const Eigen::Matrix<double, 2, 3> numeric = NumericProjectJacobian(cam, p);
  ASSERT_TRUE(JacobianNear(J, numeric, 1e-6));
  Eigen::Matrix<double, 2, 3> wrong = J;
  wrong(0, 1) += 1e-3 * J.norm();
  EXPECT_FALSE(JacobianNear(wrong, numeric, 1e-6));
  // Dropping the small distortion (the undistorted model's Jacobian) must be detected too.
  Eigen::Matrix<double, 2, 3> J0;
  EquidistantCamera(Fisheye({})).Project(p, &uv, &J0);
  EXPECT_FALSE(JacobianNear(J0, numeric, 1e-6));
}

TEST(Equidistant, UnprojectProjectRoundTrip) {
  std::mt19937 rng(41);
  for (const auto& in : AllCases()) {
    const EquidistantCamera cam(in);
    int in_image = 0;
    for (const Eigen::Vector3d& p : RandomPoints(0.995 * cam.max_theta(), 3000, rng)) {
      Eigen::Vector2d uv;
      const ProjectionStatus s = cam.Project(p, &uv);
      ASSERT_TRUE(IsProjected(s));
      if (s == ProjectionStatus::kOk) ++in_image;
      Eigen::Vector3d f;
      ASSERT_TRUE(cam.Unproject(uv, &f)) << uv.transpose();
      EXPECT_NEAR(f.norm(), 1.0, 1e-12);
      EXPECT_LT((f - p.normalized()).norm(), 1e-9) << p.transpose();
    }
    EXPECT_GT(in_image, 300);
  }
}

TEST(Equidistant, ProjectUnprojectRoundTripOnPixelGrid) {
  for (const auto& in : AllCases()) {
    const EquidistantCamera cam(in);
    double max_err = 0.0;
    int n = 0;
    for (double v = -0.5; v <= cam.height() - 0.5; v += 5.3) {
      for (double u = -0.5; u <= cam.width() - 0.5; u += 5.3) {
        Eigen::Vector3d f;
        if (!cam.Unproject({u, v}, &f)) {
          // Only the folding lenses lose the image corners.
          ASSERT_TRUE(cam.fov_limited_by_distortion()) << u << " " << v;
          continue;
        }
        Eigen::Vector2d uv;
        ASSERT_TRUE(IsProjected(cam.Project(f, &uv)));
        max_err = std::max(max_err, (uv - Eigen::Vector2d(u, v)).norm());
        ++n;
      }
    }
    EXPECT_GT(n, 4000);
    EXPECT_LT(max_err, 1e-6);
  }
}

TEST(Equidistant, UnprojectToNormalizedOnlyInFront) {
  const EquidistantCamera cam(TumVi());
  Eigen::Vector2d uv, xy;
  ASSERT_TRUE(IsProjected(cam.Project(Eigen::Vector3d(0.3, -0.2, 1.0), &uv)));
  ASSERT_TRUE(cam.UnprojectToNormalized(uv, &xy));
  EXPECT_LT((xy - Eigen::Vector2d(0.3, -0.2)).norm(), 1e-10);
  ASSERT_TRUE(IsProjected(cam.Project(Eigen::Vector3d(0.3, -0.2, -1.0), &uv)));
  Eigen::Vector3d f;
  EXPECT_TRUE(cam.Unproject(uv, &f));
  EXPECT_FALSE(cam.UnprojectToNormalized(uv, &xy));
}

}  // namespace
}  // namespace vinsm
