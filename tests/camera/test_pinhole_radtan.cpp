#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "camera_test_util.h"
#include "vinsm/camera/pinhole_radtan.h"

namespace vinsm {
namespace {

using testing::IsProjected;
using testing::JacobianNear;
using testing::NumericProjectJacobian;

CameraIntrinsics Pinhole(std::vector<double> distortion, int w = 752, int h = 480) {
  CameraIntrinsics in;
  in.model = "pinhole-radtan";
  in.width = w;
  in.height = h;
  in.fx = 458.654;
  in.fy = 457.296;
  in.cx = 367.215;
  in.cy = 248.375;
  in.distortion = std::move(distortion);
  return in;
}

// EuRoC MAV cam0 (sensor.yaml).
CameraIntrinsics Euroc() { return Pinhole({-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}); }
// Five coefficients with a negative k3: the image folds at r ~ 2.28, beyond the image.
CameraIntrinsics FiveCoeffs() { return Pinhole({-0.3, 0.1, 1e-3, -5e-4, -0.01}); }
// Strong barrel distortion folding at r = 1 / sqrt(3 * 0.5) inside the image corners.
CameraIntrinsics Folding() { return Pinhole({-0.5, 0.0, 0.0, 0.0}); }

std::vector<CameraIntrinsics> AllCases() {
  return {Euroc(), FiveCoeffs(), Folding(), Pinhole({}), Pinhole({0.2, -0.05, -2e-3, 1e-3, 0.01})};
}

// Random points with normalized radius below `r_max`, at depths 0.3 .. 30 m.
std::vector<Eigen::Vector3d> RandomPoints(double r_max, int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0), angle(-testing::kPi, testing::kPi);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) {
    const double r = r_max * std::sqrt(unit(rng));
    const double phi = angle(rng);
    const double z = 0.3 * std::pow(100.0, unit(rng));
    points.emplace_back(r * std::cos(phi) * z, r * std::sin(phi) * z, z);
  }
  return points;
}

double ValidRadius(const PinholeRadtanCamera& cam) {
  return std::min(1.3, 0.97 * cam.max_radius());
}

void ExpectMatchesOpenCv(const CameraIntrinsics& in) {
  const PinholeRadtanCamera cam(in);
  std::mt19937 rng(11);
  const std::vector<Eigen::Vector3d> points = RandomPoints(ValidRadius(cam), 2000, rng);
  std::vector<cv::Point3d> object;
  for (const auto& p : points) object.emplace_back(p.x(), p.y(), p.z());
  const cv::Matx33d K(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, in.distortion, image);
  double max_err = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    Eigen::Vector2d uv;
    const ProjectionStatus s = cam.Project(points[i], &uv);
    ASSERT_TRUE(IsProjected(s)) << ToString(s) << " for " << points[i].transpose();
    max_err = std::max(max_err, (uv - Eigen::Vector2d(image[i].x, image[i].y)).norm());
  }
  EXPECT_LT(max_err, 1e-6);
}

TEST(PinholeRadtan, MatchesOpenCvEuroc4Coefficients) { ExpectMatchesOpenCv(Euroc()); }
TEST(PinholeRadtan, MatchesOpenCv5Coefficients) { ExpectMatchesOpenCv(FiveCoeffs()); }
TEST(PinholeRadtan, MatchesOpenCvPositiveDistortion) {
  ExpectMatchesOpenCv(Pinhole({0.2, -0.05, -2e-3, 1e-3, 0.01}));
}
TEST(PinholeRadtan, MatchesOpenCvNoDistortion) { ExpectMatchesOpenCv(Pinhole({})); }

TEST(PinholeRadtan, FoldRadiusIsWhereRadialDistortionStopsIncreasing) {
  // r (1 + k1 r^2) has its maximum at r = 1 / sqrt(-3 k1).
  EXPECT_NEAR(PinholeRadtanCamera(Folding()).max_radius(), 1.0 / std::sqrt(1.5), 1e-12);
  EXPECT_TRUE(std::isinf(PinholeRadtanCamera(Euroc()).max_radius()));  // 1 - 3k1 s + 5k2 s^2 > 0
  EXPECT_TRUE(std::isinf(PinholeRadtanCamera(Pinhole({})).max_radius()));

  const PinholeRadtanCamera cam(FiveCoeffs());
  const double r = cam.max_radius();
  ASSERT_TRUE(std::isfinite(r));
  const auto radial = [](double t) {
    return t * (1 - 0.3 * t * t + 0.1 * std::pow(t, 4) - 0.01 * std::pow(t, 6));
  };
  const double h = 1e-5;
  // Increasing up to r, decreasing just after: a numeric derivative brackets the fold.
  EXPECT_GT(radial(r - h) - radial(r - 2 * h), 0.0);
  EXPECT_LT(radial(r + 2 * h) - radial(r + h), 0.0);
  for (double t = 0.0; t < r - h; t += 1e-3) EXPECT_GT(radial(t + 1e-3), radial(t)) << t;
}

TEST(PinholeRadtan, BeyondFoldIsOutsideFov) {
  const PinholeRadtanCamera cam(Folding());
  const double r = cam.max_radius();
  Eigen::Vector2d uv;
  EXPECT_EQ(cam.Project(Eigen::Vector3d(0.999 * r, 0, 1), &uv), ProjectionStatus::kOk);
  EXPECT_TRUE(uv.allFinite());
  EXPECT_EQ(cam.Project(Eigen::Vector3d(1.001 * r, 0, 1), &uv), ProjectionStatus::kOutsideFov);
  EXPECT_FALSE(uv.allFinite());
  EXPECT_EQ(cam.Project(Eigen::Vector3d(0, 5.0, 1), &uv), ProjectionStatus::kOutsideFov);

  // Pixels further from the centre than the fold's image have no preimage.
  const double rd_max = r * (1 - 0.5 * r * r);
  const auto& in = cam.intrinsics();
  Eigen::Vector3d f;
  EXPECT_FALSE(cam.Unproject({in.cx + 1.01 * rd_max * in.fx, in.cy}, &f));
  EXPECT_FALSE(cam.Unproject({-0.5, -0.5}, &f));  // the image corner is beyond the fold
  ASSERT_TRUE(cam.Unproject({in.cx + 0.99 * rd_max * in.fx, in.cy}, &f));
  EXPECT_LT(f.x() / f.z(), r);
}

TEST(PinholeRadtan, BehindCamera) {
  for (const auto& in : AllCases()) {
    const PinholeRadtanCamera cam(in);
    Eigen::Vector2d uv;
    for (const Eigen::Vector3d& p :
         {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0.2, 0), Eigen::Vector3d(0, 0, -1),
          Eigen::Vector3d(1e-12, 0, 1e-12), Eigen::Vector3d(0.3, -0.1, -2.0)}) {
      EXPECT_EQ(cam.Project(p, &uv), ProjectionStatus::kBehindCamera) << p.transpose();
      EXPECT_FALSE(uv.allFinite());
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(cam.Project(Eigen::Vector3d(nan, 0, 1), &uv), ProjectionStatus::kBehindCamera);
    EXPECT_EQ(cam.Project(Eigen::Vector3d(0, 0, nan), &uv), ProjectionStatus::kBehindCamera);
  }
}

TEST(PinholeRadtan, OutsideImageKeepsPixel) {
  const PinholeRadtanCamera cam(Euroc());
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  // x/z = 1.2 lands right of the 752 px image (u ~ 1190).
  ASSERT_EQ(cam.Project(Eigen::Vector3d(1.2, 0.0, 1.0), &uv, &J), ProjectionStatus::kOutsideImage);
  EXPECT_GT(uv.x(), cam.width() - 0.5);
  EXPECT_TRUE(J.allFinite());
  // The image boundary is [-0.5, w - 0.5): test both sides of each edge.
  Eigen::Vector3d f;
  const auto status_at = [&](double u, double v) {
    EXPECT_TRUE(cam.Unproject({u, v}, &f));
    Eigen::Vector2d p;
    return cam.Project(f, &p);
  };
  EXPECT_EQ(status_at(-0.5 + 1e-6, 100), ProjectionStatus::kOk);
  EXPECT_EQ(status_at(-0.5 - 1e-6, 100), ProjectionStatus::kOutsideImage);
  EXPECT_EQ(status_at(751.5 - 1e-6, 100), ProjectionStatus::kOk);
  EXPECT_EQ(status_at(751.5 + 1e-6, 100), ProjectionStatus::kOutsideImage);
  EXPECT_EQ(status_at(300, 479.5 - 1e-6), ProjectionStatus::kOk);
  EXPECT_EQ(status_at(300, 479.5 + 1e-6), ProjectionStatus::kOutsideImage);
}

TEST(PinholeRadtan, JacobianMatchesNumeric) {
  std::mt19937 rng(3);
  for (const auto& in : AllCases()) {
    const PinholeRadtanCamera cam(in);
    for (const Eigen::Vector3d& p : RandomPoints(ValidRadius(cam), 300, rng)) {
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J;
      ASSERT_TRUE(IsProjected(cam.Project(p, &uv, &J)));
      EXPECT_TRUE(JacobianNear(J, NumericProjectJacobian(cam, p), 1e-6)) << p.transpose();
    }
  }
}

TEST(PinholeRadtan, JacobianCheckRejectsWrongJacobians) {
  const PinholeRadtanCamera cam(Euroc());
  const Eigen::Vector3d p(0.4, -0.3, 1.7);
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  ASSERT_EQ(cam.Project(p, &uv, &J), ProjectionStatus::kOk);
  const Eigen::Matrix<double, 2, 3> numeric = NumericProjectJacobian(cam, p);
  ASSERT_TRUE(JacobianNear(J, numeric, 1e-6));
  // A 0.1 % error in one entry, and the Jacobian without the distortion term, must both fail.
  Eigen::Matrix<double, 2, 3> wrong = J;
  wrong(1, 2) *= 1.001;
  EXPECT_FALSE(JacobianNear(wrong, numeric, 1e-6));
  Eigen::Matrix<double, 2, 3> J_undistorted;
  PinholeRadtanCamera(Pinhole({})).Project(p, &uv, &J_undistorted);
  EXPECT_FALSE(JacobianNear(J_undistorted, numeric, 1e-6));
}

TEST(PinholeRadtan, DistortJacobianMatchesNumeric) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  const PinholeRadtanCamera cam(FiveCoeffs());
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d x(u(rng), u(rng));
    Eigen::Matrix2d J, numeric;
    cam.Distort(x, &J);
    const double h = 1e-6;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d a = x, b = x;
      a[k] += h;
      b[k] -= h;
      numeric.col(k) = (cam.Distort(a) - cam.Distort(b)) / (2 * h);
    }
    EXPECT_TRUE(JacobianNear(J, numeric, 1e-7));
  }
}

TEST(PinholeRadtan, UnprojectProjectRoundTrip) {
  std::mt19937 rng(17);
  for (const auto& in : AllCases()) {
    const PinholeRadtanCamera cam(in);
    int in_image = 0;
    for (const Eigen::Vector3d& p : RandomPoints(ValidRadius(cam), 3000, rng)) {
      Eigen::Vector2d uv;
      const ProjectionStatus s = cam.Project(p, &uv);
      ASSERT_TRUE(IsProjected(s));
      if (s == ProjectionStatus::kOk) ++in_image;
      Eigen::Vector3d f;
      ASSERT_TRUE(cam.Unproject(uv, &f)) << uv.transpose();
      EXPECT_NEAR(f.norm(), 1.0, 1e-12);
      EXPECT_LT((f - p.normalized()).norm(), 1e-9) << in.distortion.size() << " " << p.transpose();
    }
    EXPECT_GT(in_image, 300);
  }
}

TEST(PinholeRadtan, ProjectUnprojectRoundTripOnPixelGrid) {
  for (const auto& in :
       {Euroc(), FiveCoeffs(), Pinhole({}), Pinhole({0.2, -0.05, -2e-3, 1e-3, 0.01})}) {
    const PinholeRadtanCamera cam(in);
    double max_err = 0.0;
    int n = 0;
    for (double v = -0.5; v <= cam.height() - 0.5; v += 7.9) {
      for (double u = -0.5; u <= cam.width() - 0.5; u += 7.9) {
        Eigen::Vector3d f;
        ASSERT_TRUE(cam.Unproject({u, v}, &f)) << u << " " << v;
        Eigen::Vector2d uv;
        ASSERT_TRUE(IsProjected(cam.Project(f, &uv)));
        max_err = std::max(max_err, (uv - Eigen::Vector2d(u, v)).norm());
        ++n;
      }
    }
    EXPECT_GT(n, 5000);
    EXPECT_LT(max_err, 1e-6);
  }
  // The folding lens: every pixel either fails or round-trips inside the fold.
  const PinholeRadtanCamera cam(Folding());
  int ok = 0, failed = 0;
  for (double v = -0.5; v <= cam.height() - 0.5; v += 7.9) {
    for (double u = -0.5; u <= cam.width() - 0.5; u += 7.9) {
      Eigen::Vector2d xy, uv;
      if (!cam.UnprojectToNormalized({u, v}, &xy)) {
        ++failed;
        continue;
      }
      ++ok;
      ASSERT_LT(xy.norm(), cam.max_radius());
      ASSERT_TRUE(IsProjected(cam.Project(Eigen::Vector3d(xy.x(), xy.y(), 1.0), &uv)));
      EXPECT_LT((uv - Eigen::Vector2d(u, v)).norm(), 1e-6);
    }
  }
  EXPECT_GT(ok, 1000);
  EXPECT_GT(failed, 100);
}

TEST(PinholeRadtan, UnprojectToNormalizedMatchesBearing) {
  const PinholeRadtanCamera cam(Euroc());
  for (double u : {0.0, 100.0, 367.0, 751.0}) {
    Eigen::Vector2d xy;
    Eigen::Vector3d f;
    ASSERT_TRUE(cam.UnprojectToNormalized({u, 30.0}, &xy));
    ASSERT_TRUE(cam.Unproject({u, 30.0}, &f));
    EXPECT_LT((xy - f.head<2>() / f.z()).norm(), 1e-14);
  }
  Eigen::Vector2d xy;
  EXPECT_FALSE(cam.UnprojectToNormalized({std::numeric_limits<double>::quiet_NaN(), 3.0}, &xy));
}

}  // namespace
}  // namespace vinsm
