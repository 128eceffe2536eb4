// Renderer tests: geometry through the real camera models, depth, texture quality for the real
// front end (Shi-Tomasi + KLT), determinism.

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "vinsm/camera/camera_model.h"
#include "vinsm/core/error.h"
#include "vinsm/sim/scene.h"

namespace vinsm::sim {
namespace {

std::unique_ptr<CameraModel> Pinhole() {
  CameraIntrinsics in;
  in.model = "pinhole-radtan";
  in.width = 640;
  in.height = 480;
  in.fx = 458.6;
  in.fy = 457.3;
  in.cx = 321.2;
  in.cy = 238.4;
  in.distortion = {-0.283, 0.0739, 1.9e-4, 1.8e-5};  // EuRoC cam0-like
  return MakeCameraModel(in, "test");
}

std::unique_ptr<CameraModel> Fisheye(double f = 265.0,
                                     std::vector<double> k = {-0.011, 0.046, -0.041, 0.011}) {
  CameraIntrinsics in;
  in.model = "equidistant";
  in.width = 640;
  in.height = 480;
  in.fx = f;
  in.fy = f * 1.002;
  in.cx = 318.7;
  in.cy = 242.1;
  in.distortion = std::move(k);
  return MakeCameraModel(in, "test");
}

/// Camera-to-world rotation whose optical axis points along `forward`, rolled by `roll` rad.
Eigen::Matrix3d LookRotation(const Eigen::Vector3d& forward, double roll) {
  const Eigen::Vector3d z = forward.normalized();
  Eigen::Vector3d down = -Eigen::Vector3d::UnitZ();
  if (std::abs(z.dot(down)) > 0.95) down = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x = down.cross(z).normalized();  // camera y points down the world
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R << x, y, z;
  return Eigen::AngleAxisd(roll, z).toRotationMatrix() * R;
}

/// Pose at `eye` that sees world point X along the camera bearing `b_c`.
Pose3 PoseSeeing(const Eigen::Vector3d& eye, const Eigen::Vector3d& X, const Eigen::Vector3d& b_c,
                 double roll) {
  const Eigen::Matrix3d R_f = LookRotation(X - eye, roll);
  const Eigen::Matrix3d R_b =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), b_c).toRotationMatrix();
  return Pose3(Eigen::Quaterniond(R_f * R_b.transpose()), eye);
}

SceneSpec RoomSpec(int obstacles, std::uint64_t seed = 3) {
  SceneSpec spec;
  spec.kind = "box_room";
  spec.min_corner = {-4.0, -3.5, 0.0};
  spec.max_corner = {4.0, 3.5, 3.0};
  spec.num_obstacles = obstacles;
  spec.seed = seed;
  return spec;
}

/// Views every visible marked landmark obliquely at a random pixel and checks that the corner
/// cornerSubPix finds in the render is camera.Project(T_c_w X).
void CheckMarks(const CameraModel& camera, double distance, double margin_px) {
  const SceneSpec spec = RoomSpec(4);
  const auto scene = BuildScene(spec);
  const std::vector<Eigen::Vector3d> marks = scene->MarkedLandmarks();
  ASSERT_GE(marks.size(), 6u);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  const Eigen::Vector3d centre = 0.5 * (spec.min_corner + spec.max_corner);
  RenderOptions options;  // default sensor noise on
  cv::Mat image;
  int checked = 0;
  for (std::size_t k = 0; k < marks.size(); ++k) {
    const Eigen::Vector3d& X = marks[k];
    // Marks lie on the room's faces: the normal points inwards from the bound X touches.
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int a = 0; a < 3; ++a) {
      if (std::abs(X[a] - spec.min_corner[a]) < 1e-6) n[a] = 1.0;
      if (std::abs(X[a] - spec.max_corner[a]) < 1e-6) n[a] = -1.0;
    }
    ASSERT_DOUBLE_EQ(n.norm(), 1.0) << X.transpose();
    // Oblique (up to ~50 deg), leaning towards the room centre.
    const Eigen::Vector3d view =
        (n + 0.6 * (centre - X).normalized() + 0.3 * Eigen::Vector3d(uni(rng), uni(rng), uni(rng)))
            .normalized();
    const Eigen::Vector3d eye = X + distance * view;
    if (scene->Clearance(eye) < 0.1) continue;
    double t = 0.0, intensity = 0.0;
    ASSERT_TRUE(scene->Cast(eye, X - eye, 1e-3, &t, &intensity));
    if (std::abs(t - (X - eye).norm()) > 1e-3) continue;  // hidden behind an obstacle

    // A random pixel away from the border: the mark is seen through the distortion.
    const Eigen::Vector2d target(
        margin_px + (camera.width() - 2 * margin_px) * 0.5 * (1 + uni(rng)),
        margin_px + (camera.height() - 2 * margin_px) * 0.5 * (1 + uni(rng)));
    Eigen::Vector3d b_c;
    ASSERT_TRUE(camera.Unproject(target, &b_c));
    const Pose3 T_w_c = PoseSeeing(eye, X, b_c, 0.5 * uni(rng));
    scene->Render(camera, T_w_c, options, 100 + k, &image, nullptr);

    Eigen::Vector2d predicted;
    ASSERT_EQ(camera.Project(T_w_c.Inverse() * X, &predicted), ProjectionStatus::kOk);
    ASSERT_LT((predicted - target).norm(), 1e-6);
    // Start away from the answer: the refinement must find the rendered corner itself.
    std::vector<cv::Point2f> corner{cv::Point2f(static_cast<float>(predicted.x() + 1.4),
                                                static_cast<float>(predicted.y() - 1.1))};
    cv::cornerSubPix(image, corner, cv::Size(4, 4), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-4));
    const double err = std::hypot(corner[0].x - predicted.x(), corner[0].y - predicted.y());
    EXPECT_LT(err, 0.3) << "mark " << k << " at " << X.transpose() << " pixel "
                        << predicted.transpose();
    ++checked;
  }
  EXPECT_GE(checked, 6);
}

TEST(Render, MarkedLandmarkAtPinholeRadtanProjection) { CheckMarks(*Pinhole(), 1.3, 40.0); }

TEST(Render, MarkedLandmarkAtEquidistantProjection) { CheckMarks(*Fisheye(), 0.8, 60.0); }

/// Analytic camera-frame z of every pixel in an empty room (plane intersections in double).
double RoomZ(const CameraModel& camera, const Pose3& T_w_c, const SceneSpec& spec, int u, int v) {
  Eigen::Vector3d b;
  if (!camera.Unproject(Eigen::Vector2d(u, v), &b)) return -1.0;
  const Eigen::Vector3d d = T_w_c.q * b;
  double t = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    const double wall = d[k] > 0 ? spec.max_corner[k] : spec.min_corner[k];
    t = std::min(t, (wall - T_w_c.p[k]) / d[k]);
  }
  return t * b.z();
}

TEST(Render, DepthIsCameraZOfRoomPlanes) {
  SceneSpec spec = RoomSpec(0);
  const auto scene = BuildScene(spec);
  const auto camera = Pinhole();
  RenderOptions options;
  options.noise_sigma = 0.0;
  options.depth_max_m = 20.0;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  cv::Mat image, depth;
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::Vector3d eye(2.5 * uni(rng), 2.0 * uni(rng), 1.5 + 0.8 * uni(rng));
    const Pose3 T_w_c(Eigen::Quaterniond(LookRotation(
                          Eigen::Vector3d(uni(rng), uni(rng), 0.5 * uni(rng)), uni(rng))),
                      eye);
    scene->Render(*camera, T_w_c, options, 1, &image, &depth);
    ASSERT_EQ(depth.type(), CV_16UC1);
    double max_err = 0.0;
    int valid = 0;
    for (int v = 0; v < depth.rows; v += 3) {
      for (int u = 0; u < depth.cols; u += 3) {
        const double z = RoomZ(*camera, T_w_c, spec, u, v);
        const int mm = depth.at<std::uint16_t>(v, u);
        if (z < options.depth_min_m || z > options.depth_max_m) {
          EXPECT_EQ(mm, 0) << "z = " << z;
          continue;
        }
        ++valid;
        max_err = std::max(max_err, std::abs(mm * 1e-3 - z));
      }
    }
    EXPECT_GT(valid, 30000);
    EXPECT_LT(max_err, 1e-3);
  }
}

TEST(Render, DepthIsCameraZInsidePipe) {
  SceneSpec spec;
  spec.kind = "vent_pipe";
  spec.min_corner = {-6.0, -1.0, 0.0};
  spec.max_corner = {6.0, 1.0, 2.0};
  spec.pipe_radius = 0.55;
  spec.pipe_axis_point = {0.0, 0.2, 1.1};
  const auto scene = BuildScene(spec);
  const auto camera = Fisheye();
  RenderOptions options;
  options.noise_sigma = 0.0;
  options.depth_min_m = 0.05;
  options.depth_max_m = 15.0;
  const Eigen::Vector3d eye(-4.5, 0.35, 0.95);
  const Pose3 T_w_c(Eigen::Quaterniond(LookRotation(Eigen::Vector3d(1.0, 0.15, -0.1), 0.3)), eye);
  cv::Mat image, depth;
  scene->Render(*camera, T_w_c, options, 1, &image, &depth);
  double max_err = 0.0;
  int valid = 0, on_wall = 0;
  for (int v = 0; v < depth.rows; v += 3) {
    for (int u = 0; u < depth.cols; u += 3) {
      Eigen::Vector3d b;
      if (!camera->Unproject(Eigen::Vector2d(u, v), &b)) continue;
      const Eigen::Vector3d d = T_w_c.q * b;
      // Far root of |(o + t d)_yz - axis|^2 = r^2, or an end cap.
      const double oy = eye.y() - spec.pipe_axis_point.y(), oz = eye.z() - spec.pipe_axis_point.z();
      const double a = d.y() * d.y() + d.z() * d.z();
      const double bq = oy * d.y() + oz * d.z();
      const double c = oy * oy + oz * oz - spec.pipe_radius * spec.pipe_radius;
      double t =
          a > 0 ? (-bq + std::sqrt(bq * bq - a * c)) / a : std::numeric_limits<double>::infinity();
      const double t_cap =
          ((d.x() > 0 ? spec.max_corner.x() : spec.min_corner.x()) - eye.x()) / d.x();
      if (t_cap < t) {
        t = t_cap;
      } else {
        ++on_wall;
      }
      const double z = t * b.z();
      const int mm = depth.at<std::uint16_t>(v, u);
      if (z < options.depth_min_m || z > options.depth_max_m) {
        EXPECT_EQ(mm, 0);
        continue;
      }
      ++valid;
      max_err = std::max(max_err, std::abs(mm * 1e-3 - z));
    }
  }
  EXPECT_GT(on_wall, 20000);
  EXPECT_GT(valid, 20000);
  EXPECT_LT(max_err, 1e-3);
}

TEST(Render, DepthNoiseGrowsWithSquaredDistance) {
  const auto scene = BuildScene(RoomSpec(0));
  const auto camera = Pinhole();
  RenderOptions clean;
  clean.noise_sigma = 0.0;
  RenderOptions noisy = clean;
  noisy.depth_noise_sigma_1m = 0.01;
  const Pose3 T_w_c(Eigen::Quaterniond(LookRotation(Eigen::Vector3d::UnitX(), 0.0)),
                    Eigen::Vector3d(0.0, 0.0, 1.5));
  cv::Mat image, d0, d1;
  scene->Render(*camera, T_w_c, clean, 5, &image, &d0);
  scene->Render(*camera, T_w_c, noisy, 5, &image, &d1);
  // (noisy - clean) / z^2 has the standard deviation of the noise at 1 m.
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int v = 0; v < d0.rows; ++v) {
    for (int u = 0; u < d0.cols; ++u) {
      const double z = d0.at<std::uint16_t>(v, u) * 1e-3;
      if (z < 1.0 || d1.at<std::uint16_t>(v, u) == 0) continue;
      const double e = (d1.at<std::uint16_t>(v, u) * 1e-3 - z) / (z * z);
      sum += e;
      sum2 += e * e;
      ++n;
    }
  }
  ASSERT_GT(n, 250000);
  const double mean = sum / n;
  EXPECT_NEAR(std::sqrt(sum2 / n - mean * mean), noisy.depth_noise_sigma_1m, 5e-4);
  EXPECT_NEAR(mean, 0.0, 2e-4);
}

int CountCorners(const cv::Rect& roi, const std::vector<cv::Point2f>& pts) {
  return static_cast<int>(std::count_if(pts.begin(), pts.end(), [&](const cv::Point2f& p) {
    return roi.contains(cv::Point(static_cast<int>(p.x), static_cast<int>(p.y)));
  }));
}

TEST(Render, PoorSurfaceHasNoCornersRichSurfaceHundreds) {
  SceneSpec spec = RoomSpec(0);
  spec.poor_surfaces = {"wall_xmax"};
  const auto scene = BuildScene(spec);
  const auto camera = Pinhole();
  const RenderOptions options;
  const Eigen::Vector3d eye(3.0, 0.0, 1.5);  // 1 m from the poor wall: it fills the view
  cv::Mat poor, rich;
  scene->Render(*camera, Pose3(Eigen::Quaterniond(LookRotation(Eigen::Vector3d::UnitX(), 0)), eye),
                options, 1, &poor, nullptr);
  scene->Render(*camera, Pose3(Eigen::Quaterniond(LookRotation(-Eigen::Vector3d::UnitX(), 0)), eye),
                options, 2, &rich, nullptr);
  // One image as a front end would see it: the relative quality level applies to both halves.
  cv::Mat both;
  cv::hconcat(rich, poor, both);
  std::vector<cv::Point2f> pts;
  cv::goodFeaturesToTrack(both, pts, 3000, 0.01, 7.0);
  const int n_rich = CountCorners(cv::Rect(0, 0, 640, 480), pts);
  const int n_poor = CountCorners(cv::Rect(640, 0, 640, 480), pts);
  EXPECT_GT(n_rich, 400);
  EXPECT_LE(n_poor, 2);
  // The poor wall is dark and flat: only the sensor noise varies.
  cv::Scalar mean, stddev;
  cv::meanStdDev(poor, mean, stddev);
  EXPECT_LT(mean[0], 30.0);
  EXPECT_NEAR(stddev[0], options.noise_sigma, 0.5);
}

TEST(Render, TextureDoesNotRepeat) {
  const auto scene = BuildScene(RoomSpec(0));
  const auto camera = Pinhole();
  RenderOptions options;
  options.noise_sigma = 0.0;
  cv::Mat image;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  int patches = 0;
  std::vector<double> near_maxima, far_maxima;
  for (int view = 0; view < 4; ++view) {
    const Eigen::Vector3d eye(1.5 * uni(rng), 1.5 * uni(rng), 1.4);
    const Eigen::Vector3d fwd(std::cos(view * 1.57), std::sin(view * 1.57), -0.3 * (view % 2));
    scene->Render(*camera, Pose3(Eigen::Quaterniond(LookRotation(fwd, 0.1)), eye), options, 1,
                  &image, nullptr);
    std::vector<cv::Point2f> pts;
    cv::goodFeaturesToTrack(image(cv::Rect(80, 80, 480, 320)), pts, 12, 0.01, 30.0);
    for (const cv::Point2f& p0 : pts) {
      const cv::Point p(static_cast<int>(p0.x) + 80, static_cast<int>(p0.y) + 80);
      const int half = 10, search = 60;
      const cv::Mat patch = image(cv::Rect(p.x - half, p.y - half, 2 * half + 1, 2 * half + 1));
      const cv::Rect area(p.x - half - search, p.y - half - search, 2 * (half + search) + 1,
                          2 * (half + search) + 1);
      if ((area & cv::Rect(0, 0, image.cols, image.rows)) != area) continue;
      cv::Mat ncc;
      cv::matchTemplate(image(area), patch, ncc, cv::TM_CCOEFF_NORMED);
      // Away from the true position (where NCC = 1): no copy of the patch. Near it a straight
      // edge of a large shape still correlates with itself when shifted along the edge.
      cv::circle(ncc, cv::Point(search, search), 8, cv::Scalar(-1.0), cv::FILLED);
      double near_max = 0.0;
      cv::minMaxLoc(ncc, nullptr, &near_max);
      cv::circle(ncc, cv::Point(search, search), 24, cv::Scalar(-1.0), cv::FILLED);
      double far_max = 0.0;
      cv::minMaxLoc(ncc, nullptr, &far_max);
      EXPECT_LT(far_max, 0.9) << "view " << view << " at " << p;  // a repeat scores ~1
      near_maxima.push_back(near_max);
      far_maxima.push_back(far_max);
      ++patches;
    }
  }
  std::sort(near_maxima.begin(), near_maxima.end());
  std::sort(far_maxima.begin(), far_maxima.end());
  std::printf("NCC of shifted patches: median %.2f / %.2f, max %.2f / %.2f (8 / 24 px away)\n",
              near_maxima[near_maxima.size() / 2], far_maxima[far_maxima.size() / 2],
              near_maxima.back(), far_maxima.back());
  EXPECT_LT(far_maxima[far_maxima.size() / 2], 0.75);
  EXPECT_GE(patches, 30);
}

TEST(Render, KltTracksWithSubPixelErrorAgainstGeometry) {
  const auto scene = BuildScene(RoomSpec(6, 9));
  const auto camera = Pinhole();
  const RenderOptions options;
  const Eigen::Vector3d eye(0.4, -0.3, 1.3);
  const Pose3 T1(Eigen::Quaterniond(LookRotation(Eigen::Vector3d(1.0, 0.6, -0.25), 0.05)), eye);
  const Pose3 delta(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.007, Eigen::Vector3d(0.3, 1.0, 0.2).normalized())),
      Eigen::Vector3d(0.011, -0.007, 0.006));  // 1.4 cm, 0.4 deg
  const Pose3 T2 = T1 * delta;
  cv::Mat im1, im2, depth1;
  scene->Render(*camera, T1, options, 1, &im1, &depth1);
  scene->Render(*camera, T2, options, 2, &im2, nullptr);

  std::vector<cv::Point2f> p1, p2;
  cv::goodFeaturesToTrack(im1, p1, 600, 0.01, 8.0);
  ASSERT_GT(p1.size(), 300u);
  std::vector<std::uint8_t> status;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(im1, im2, p1, p2, status, err, cv::Size(21, 21), 3);

  std::vector<double> errors;
  for (std::size_t k = 0; k < p1.size(); ++k) {
    if (!status[k]) continue;
    const int u = static_cast<int>(std::lround(p1[k].x)),
              v = static_cast<int>(std::lround(p1[k].y));
    if (u < 4 || v < 4 || u >= im1.cols - 4 || v >= im1.rows - 4) continue;
    // Skip corners on occlusion edges: the KLT window straddles two depths.
    double zmin = 1e9, zmax = 0.0;
    for (int dv = -4; dv <= 4; dv += 2) {
      for (int du = -4; du <= 4; du += 2) {
        const double z = depth1.at<std::uint16_t>(v + dv, u + du) * 1e-3;
        zmin = std::min(zmin, z);
        zmax = std::max(zmax, z);
      }
    }
    if (zmin <= 0.0 || zmax > 1.05 * zmin) continue;
    // Ground truth: unproject, intersect the scene, reproject into the second camera.
    Eigen::Vector3d b;
    ASSERT_TRUE(camera->Unproject(Eigen::Vector2d(p1[k].x, p1[k].y), &b));
    double t = 0.0, intensity = 0.0;
    ASSERT_TRUE(scene->Cast(T1.p, T1.q * b, 1e-3, &t, &intensity));
    const Eigen::Vector3d X = T1.p + t * (T1.q * b);
    Eigen::Vector2d uv2;
    if (camera->Project(T2.Inverse() * X, &uv2) != ProjectionStatus::kOk) continue;
    errors.push_back(std::hypot(p2[k].x - uv2.x(), p2[k].y - uv2.y()));
  }
  ASSERT_GT(errors.size(), 200u);
  std::sort(errors.begin(), errors.end());
  const double median = errors[errors.size() / 2];
  const double p90 = errors[errors.size() * 9 / 10];
  RecordProperty("median_px", std::to_string(median));
  RecordProperty("p90_px", std::to_string(p90));
  std::printf("KLT vs geometry: %zu tracks, median %.3f px, 90%% %.3f px, max %.3f px\n",
              errors.size(), median, p90, errors.back());
  EXPECT_LT(median, 0.1);
  EXPECT_LT(p90, 0.3);
}

TEST(Render, SameSeedsGiveIdenticalBytes) {
  SceneSpec spec = RoomSpec(5, 21);
  const auto a = BuildScene(spec);
  const auto b = BuildScene(spec);
  spec.seed = 22;
  const auto other = BuildScene(spec);
  const auto camera = Fisheye();
  const RenderOptions options;
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d(0.3, 1.0, -0.2), 0.2)),
                Eigen::Vector3d(0.2, -0.4, 1.2));
  cv::Mat i1, i2, i3, i4, d1, d2;
  a->Render(*camera, T, options, 77, &i1, &d1);
  b->Render(*camera, T, options, 77, &i2, &d2);
  EXPECT_EQ(cv::norm(i1, i2, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(d1, d2, cv::NORM_INF), 0.0);
  a->Render(*camera, T, options, 78, &i3, nullptr);
  EXPECT_GT(cv::norm(i1, i3, cv::NORM_L1), 0.0);  // noise follows the noise seed
  other->Render(*camera, T, options, 77, &i4, nullptr);
  EXPECT_GT(cv::norm(i1, i4, cv::NORM_L1) / i1.total(), 10.0);  // textures follow the scene seed
  EXPECT_EQ(a->MarkedLandmarks(), b->MarkedLandmarks());
}

TEST(Render, OutputBuffersAreReused) {
  const auto scene = BuildScene(RoomSpec(2));
  const auto camera = Pinhole();
  cv::Mat image, depth;
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d::UnitY(), 0.0)),
                Eigen::Vector3d(0.0, 0.0, 1.0));
  scene->Render(*camera, T, RenderOptions{}, 1, &image, &depth);
  const std::uint8_t* pixels = image.data;
  const std::uint8_t* depths = depth.data;
  scene->Render(*camera, T, RenderOptions{}, 2, &image, &depth);
  EXPECT_EQ(image.data, pixels);
  EXPECT_EQ(depth.data, depths);
}

TEST(Render, PixelsOutsideTheFieldOfViewAreBlack) {
  const auto scene = BuildScene(RoomSpec(0));
  const auto camera = Fisheye(120.0, {});  // image corners lie beyond theta = pi
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d::UnitX(), 0.0)),
                Eigen::Vector3d(0.0, 0.0, 1.5));
  cv::Mat image, depth;
  scene->Render(*camera, T, RenderOptions{}, 1, &image, &depth);
  Eigen::Vector3d b;
  ASSERT_FALSE(camera->Unproject(Eigen::Vector2d(0, 0), &b));
  EXPECT_EQ(image.at<std::uint8_t>(0, 0), 0);
  EXPECT_EQ(image.at<std::uint8_t>(479, 639), 0);
  EXPECT_EQ(depth.at<std::uint16_t>(0, 0), 0);
  EXPECT_GT(cv::mean(image(cv::Rect(220, 140, 200, 200)))[0], 20.0);
  EXPECT_GT(cv::countNonZero(depth(cv::Rect(220, 140, 200, 200))), 39000);
}

TEST(Render, SupersamplingAgreesWithMipFiltering) {
  const auto scene = BuildScene(RoomSpec(0));
  const auto camera = Pinhole();
  RenderOptions mip;
  mip.noise_sigma = 0.0;
  RenderOptions ss = mip;
  ss.supersample = 4;
  // A wall 7.5 m away: minification by about 2.7 mip levels. (At grazing incidence isotropic
  // mip-mapping blurs more than the area average: the footprint uses 1 / cos(incidence).)
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d(1.0, 0.25, -0.1), 0.0)),
                Eigen::Vector3d(-3.5, 0.0, 1.5));
  cv::Mat a, b, da, db;
  scene->Render(*camera, T, mip, 1, &a, &da);
  scene->Render(*camera, T, ss, 1, &b, &db);
  EXPECT_EQ(cv::norm(da, db, cv::NORM_INF), 0.0);  // depth is always the pixel-centre ray
  // The single mip-filtered ray approximates the area average of 16 rays. Trilinear filtering
  // is a wider kernel (blurrier) than the box average, so compare at the scale of the tracker's
  // first pyramid levels: aliasing would show there, sharpness differences do not.
  cv::Mat fa, fb;
  cv::GaussianBlur(a, fa, cv::Size(0, 0), 2.0);
  cv::GaussianBlur(b, fb, cv::Size(0, 0), 2.0);
  const double mean_abs = cv::norm(fa, fb, cv::NORM_L1) / a.total();
  std::printf("mip vs 4x4 supersampling after blur: mean |difference| %.2f grey levels\n",
              mean_abs);
  EXPECT_LT(mean_abs, 3.5);  // measured 1.4 (2.4 before anisotropic taps); 2x2 vs 4x4: 1.1
  EXPECT_NEAR(cv::mean(a)[0], cv::mean(b)[0], 2.0);
}

/// Mean absolute Laplacian (3x3) over `roi`: how much fine detail an image keeps.
double Detail(const cv::Mat& image, const cv::Rect& roi) {
  cv::Mat lap;
  cv::Laplacian(image, lap, CV_32F);
  return cv::mean(cv::abs(lap(roi)))[0];
}

TEST(Render, GrazingFloorKeepsTheDetailOfSupersampling) {
  const auto scene = BuildScene(RoomSpec(0));
  const auto camera = Pinhole();
  RenderOptions mip;
  mip.noise_sigma = 0.0;
  RenderOptions ss = mip;
  ss.supersample = 4;
  // 0.5 m above the floor, looking 8 deg down: the floor below the horizon is seen at 70-88 deg
  // incidence, anisotropy 3 to 30.
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d(1.0, 0.1, -0.14), 0.0)),
                Eigen::Vector3d(-3.0, 0.0, 0.5));
  cv::Mat a, b;
  scene->Render(*camera, T, mip, 1, &a, nullptr);
  scene->Render(*camera, T, ss, 1, &b, nullptr);
  const cv::Rect floor(40, 330, 560, 140);
  const double ratio = Detail(a, floor) / Detail(b, floor);
  cv::Mat fa, fb;
  cv::GaussianBlur(a, fa, cv::Size(0, 0), 1.0);
  cv::GaussianBlur(b, fb, cv::Size(0, 0), 1.0);
  const double mean_abs = cv::norm(fa(floor), fb(floor), cv::NORM_L1) / floor.area();
  std::printf("grazing floor: detail %.2f of 4x4 supersampling, mean |difference| %.2f\n", ratio,
              mean_abs);
  // Measured: isotropic filtering sized by the major axis kept 0.50 of the detail (mean
  // |difference| 4.4), 2 anisotropic taps keep 0.68 (2.0). Aliasing would show as more detail
  // than the area average.
  EXPECT_GT(ratio, 0.6);
  EXPECT_LT(ratio, 1.3);
  EXPECT_LT(mean_abs, 3.0);
}

TEST(Render, ExposureGainScalesIntensity) {
  const auto scene = BuildScene(RoomSpec(0));
  const auto camera = Pinhole();
  RenderOptions unit;
  unit.noise_sigma = 0.0;
  RenderOptions half = unit;
  half.exposure_gain = 0.5;
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d::UnitY(), 0.0)),
                Eigen::Vector3d(0.0, 0.0, 1.5));
  cv::Mat a, b;
  scene->Render(*camera, T, unit, 1, &a, nullptr);
  scene->Render(*camera, T, half, 1, &b, nullptr);
  EXPECT_NEAR(cv::mean(b)[0], 0.5 * cv::mean(a)[0], 1.0);
}

TEST(Scene, ObstaclesKeepClearOfGivenPoints) {
  // Points on a ring where obstacles would otherwise stand.
  std::vector<Eigen::Vector3d> ring;
  for (int k = 0; k < 72; ++k) {
    const double a = 2.0 * M_PI * k / 72.0;
    for (double z : {0.5, 1.5, 2.5}) ring.emplace_back(3.0 * std::cos(a), 2.6 * std::sin(a), z);
  }
  SceneSpec spec = RoomSpec(12, 4);
  spec.texels_per_metre = 100.0;
  auto min_clearance = [&](const Scene& scene) {
    double c = 1e9;
    for (const Eigen::Vector3d& p : ring) c = std::min(c, scene.Clearance(p));
    return c;
  };
  EXPECT_LT(min_clearance(*BuildScene(spec)), 0.3);  // without the constraint they collide
  spec.keep_clear = ring;
  spec.keep_clear_radius = 0.4;
  const auto scene = BuildScene(spec);
  EXPECT_GE(min_clearance(*scene), 0.4 - 1e-9);
  // Rendering shows them: some view is not just the room.
  EXPECT_LT(scene->Clearance(Eigen::Vector3d(0.0, 0.0, 1.5)), 3.5);
}

TEST(Scene, ClearanceOfRoomAndPipe) {
  const auto room = BuildScene(RoomSpec(0));
  EXPECT_NEAR(room->Clearance(Eigen::Vector3d(0.0, 0.0, 1.0)), 1.0, 1e-9);
  EXPECT_NEAR(room->Clearance(Eigen::Vector3d(3.5, 0.0, 1.5)), 0.5, 1e-9);
  EXPECT_LT(room->Clearance(Eigen::Vector3d(5.0, 0.0, 1.5)), 0.0);
  SceneSpec pipe;
  pipe.kind = "vent_pipe";
  pipe.pipe_radius = 0.5;
  pipe.pipe_axis_point = {0.0, 0.0, 1.0};
  const auto p = BuildScene(pipe);
  EXPECT_NEAR(p->Clearance(Eigen::Vector3d(0.0, 0.1, 1.0)), 0.4, 1e-6);
  EXPECT_LT(p->Clearance(Eigen::Vector3d(0.0, 0.0, 1.6)), 0.0);
}

TEST(Scene, EveryKindRendersTrackableImages) {
  for (const char* kind : {"box_room", "corridor", "vent_pipe", "hall"}) {
    SceneSpec spec;
    spec.kind = kind;
    Eigen::Vector3d eye(0.0, 0.0, 1.2), fwd(1.0, 0.2, -0.1);
    if (spec.kind == "corridor") {
      spec.min_corner = {-10.0, -1.2, 0.0};
      spec.max_corner = {10.0, 1.2, 2.6};
    } else if (spec.kind == "hall") {
      spec.min_corner = {-15.0, -12.0, 0.0};
      spec.max_corner = {15.0, 12.0, 8.0};
      spec.num_obstacles = 12;
      eye.z() = 1.8;
    } else if (spec.kind == "vent_pipe") {
      spec.pipe_axis_point = {0.0, 0.0, 1.2};
      spec.pipe_radius = 0.6;
    }
    const auto scene = BuildScene(spec);
    ASSERT_GT(scene->Clearance(eye), 0.2) << kind;
    cv::Mat image;
    scene->Render(*Pinhole(), Pose3(Eigen::Quaterniond(LookRotation(fwd, 0.0)), eye),
                  RenderOptions{}, 1, &image, nullptr);
    std::vector<cv::Point2f> pts;
    cv::goodFeaturesToTrack(image, pts, 1000, 0.01, 10.0);
    EXPECT_GT(pts.size(), 250u) << kind;
    EXPECT_FALSE(scene->MarkedLandmarks().empty()) << kind;
  }
}

TEST(Scene, RejectsInvalidSpecs) {
  SceneSpec bad_kind;
  bad_kind.kind = "cave";
  EXPECT_THROW(BuildScene(bad_kind), Error);
  SceneSpec flat;
  flat.max_corner.z() = flat.min_corner.z() + 0.1;
  EXPECT_THROW(BuildScene(flat), Error);
  SceneSpec surface;
  surface.poor_surfaces = {"pipe"};  // not a box_room surface
  EXPECT_THROW(BuildScene(surface), Error);
  SceneSpec poor_box;
  poor_box.poor_boxes.emplace_back(Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(0, 2, 2));
  EXPECT_THROW(BuildScene(poor_box), Error);
  SceneSpec pipe;
  pipe.kind = "vent_pipe";
  pipe.pipe_radius = 0.0;
  EXPECT_THROW(BuildScene(pipe), Error);
  try {
    BuildScene(bad_kind);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cave"), std::string::npos);
  }
  const auto scene = BuildScene(RoomSpec(0));
  RenderOptions options;
  options.supersample = 0;
  cv::Mat image;
  EXPECT_THROW(scene->Render(*Pinhole(), Pose3(), options, 1, &image, nullptr), Error);
}

TEST(Scene, PoorBoxIsFeaturePoor) {
  SceneSpec spec = RoomSpec(0);
  spec.poor_boxes.emplace_back(Eigen::Vector3d(2.0, -2.0, 0.0), Eigen::Vector3d(2.5, 2.0, 3.0));
  const auto scene = BuildScene(spec);
  const Pose3 T(Eigen::Quaterniond(LookRotation(Eigen::Vector3d::UnitX(), 0.0)),
                Eigen::Vector3d(1.0, 0.0, 1.5));  // the black slab fills the view
  cv::Mat image, depth;
  scene->Render(*Pinhole(), T, RenderOptions{}, 1, &image, &depth);
  EXPECT_NEAR(depth.at<std::uint16_t>(240, 320), 1000, 2);
  cv::Scalar mean, stddev;
  cv::meanStdDev(image(cv::Rect(200, 150, 240, 180)), mean, stddev);
  EXPECT_LT(mean[0], 30.0);
  EXPECT_LT(stddev[0], 3.0);
}

}  // namespace
}  // namespace vinsm::sim
