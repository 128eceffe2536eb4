#include "vinsm/backend/sfm_initialization.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <ceres/autodiff_cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <ceres/sphere_manifold.h>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "pnp.h"
#include "vinsm/backend/factors/triangulation.h"

namespace vinsm::backend {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;

// PnP needs this many RANSAC inliers (capped by SfmOptions::min_correspondences) to register a
// frame: fewer leave a 6-DoF pose poorly constrained under pixel noise.
constexpr int kMaxMinPnpInliers = 10;
// New tracks are triangulated only when two of their registered rays are at least this far
// apart (rad): nearly parallel rays give arbitrary depths that only slow the adjustment.
constexpr double kMinTriangulationAngle = 0.5 * 3.14159265358979323846 / 180.0;
// Largest reprojection error (in units of SfmOptions::ransac_threshold) of an observation kept
// for triangulation and the second adjustment pass: 3 px at the default threshold.
constexpr double kMaxTriangulationError = 3.0;
// RANSAC confidence of the essential matrix and PnP.
constexpr double kRansacConfidence = 0.999;
constexpr int kPnpIterations = 100;

// Observations rejected by PnP RANSAC, triangulation or the adjustment are kept but flagged.
struct Observation {
  int frame = 0;
  Vector2d xy = Vector2d::Zero();
  bool inlier = true;
};
// A track's observations in frame order.
using Track = std::vector<Observation>;

Vector3d Bearing(const Vector2d& xy) { return xy.homogeneous().normalized(); }

// Angle between two vectors, accurate also for small angles.
double Angle(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Mean rotation-compensated parallax (rad): the angles between the bearings f_b and R_b_a f_a.
double CompensatedParallax(const Matrix3d& R_b_a, const std::vector<Vector3d>& f_a,
                           const std::vector<Vector3d>& f_b) {
  double sum = 0.0;
  for (std::size_t i = 0; i < f_a.size(); ++i) sum += Angle(f_b[i], R_b_a * f_a[i]);
  return f_a.empty() ? 0.0 : sum / static_cast<double>(f_a.size());
}

// Relative pose of the reference pair: T_b_a maps frame a's camera to frame b's, |t| = 1,
// and the ids of the features that passed RANSAC and the cheirality test.
struct PairPose {
  Pose3 T_b_a;
  std::vector<std::int64_t> inlier_ids;
  double parallax = 0.0;
};

// Normalized-plane reprojection of a point X_l by a camera with orientation q_l_c and centre
// c_l, divided by the RANSAC threshold so that one unit is about one pixel.
struct ReprojectionResidual {
  ReprojectionResidual(const Vector2d& xy_in, double inv_sigma_in)
      : xy(xy_in), inv_sigma(inv_sigma_in) {}

  template <typename T>
  bool operator()(const T* q, const T* c, const T* X, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q_l_c(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> c_l(c);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> X_l(X);
    const Eigen::Matrix<T, 3, 1> P = q_l_c.conjugate() * (X_l - c_l);
    r[0] = (P.x() / P.z() - xy.x()) * inv_sigma;
    r[1] = (P.y() / P.z() - xy.y()) * inv_sigma;
    return true;
  }

  Vector2d xy;
  double inv_sigma;
};

class MonocularSfm {
 public:
  MonocularSfm(const std::vector<SfmFrame>& frames, const SfmOptions& options)
      : frames_(frames), options_(options), n_(static_cast<int>(frames.size())) {}

  // OpenCV reports degenerate input (e.g. identical points) by exceptions; they become a
  // failure like every other bad input.
  SfmResult Run() {
    try {
      return RunUnchecked();
    } catch (const cv::Exception& e) {
      return Fail(std::string("OpenCV: ") + e.what());
    }
  }

 private:
  SfmResult RunUnchecked() {
    if (n_ < 2) return Fail("needs at least 2 frames, got " + std::to_string(n_));
    if (!(options_.ransac_threshold > 0.0) || options_.min_correspondences < 5) {
      return Fail("ransac_threshold must be positive and min_correspondences at least 5");
    }
    if (std::optional<std::string> error = BuildTracks()) return Fail(*error);
    std::optional<PairPose> pair = FindReferencePair();
    if (!pair) return Fail(pair_failure_);

    T_l_c_.assign(static_cast<std::size_t>(n_), Pose3());
    registered_.assign(static_cast<std::size_t>(n_), false);
    const int last = n_ - 1;
    registered_[static_cast<std::size_t>(l_)] = true;
    registered_[static_cast<std::size_t>(last)] = true;
    T_l_c_[static_cast<std::size_t>(last)] = pair->T_b_a.Inverse();
    for (const std::int64_t id : pair->inlier_ids) {
      const std::optional<Vector3d> X = TriangulateTrack(&tracks_.at(id), 0.0);
      if (X) points_[id] = *X;
    }
    // Outward from the pair, each frame started from its registered neighbour.
    for (int i = l_ + 1; i < last; ++i) {
      if (!Register(i, i - 1)) return Fail(register_failure_);
      TriangulateNewTracks();
    }
    for (int i = l_ - 1; i >= 0; --i) {
      if (!Register(i, i + 1)) return Fail(register_failure_);
      TriangulateNewTracks();
    }
    // A second pass with the observations re-classified by the first one.
    if (std::optional<std::string> error = BundleAdjust()) return Fail(*error);
    if (ReclassifyObservations() > 0) {
      if (std::optional<std::string> error = BundleAdjust()) return Fail(*error);
    }

    // Re-express in frame 0's camera; a rigid change keeps |c_l - c_last| = 1.
    SfmResult result;
    const Pose3 T_c0_l = T_l_c_[0].Inverse();
    result.T_c0_c.reserve(static_cast<std::size_t>(n_));
    for (const Pose3& T_l_c : T_l_c_) result.T_c0_c.push_back(T_c0_l * T_l_c);
    for (const auto& [id, X_l] : points_) {
      bool in_front = true;
      for (const Observation& o : tracks_.at(id)) {
        in_front =
            in_front &&
            (!o.inlier || (T_l_c_[static_cast<std::size_t>(o.frame)].Inverse() * X_l).z() > 0.0);
      }
      if (in_front) result.points.emplace(id, T_c0_l * X_l);
    }
    result.reference_frame = l_;
    result.ok = true;
    return result;
  }

  static SfmResult Fail(const std::string& why) {
    SfmResult result;
    result.failure = "SolveMonocularSfm: " + why;
    return result;
  }

  std::optional<std::string> BuildTracks() {
    for (int k = 0; k < n_; ++k) {
      for (const auto& [id, xy] : frames_[static_cast<std::size_t>(k)].features) {
        if (!xy.allFinite()) {
          return "frame " + std::to_string(k) + " track " + std::to_string(id) +
                 ": non-finite coordinates";
        }
        Track& track = tracks_[id];
        if (!track.empty() && track.back().frame == k) {
          return "frame " + std::to_string(k) + " lists track " + std::to_string(id) + " twice";
        }
        track.push_back({k, xy, true});
      }
    }
    return std::nullopt;
  }

  // Observation of a track in frame k, or nullptr.
  static Observation* Find(Track& track, int k) {
    for (Observation& o : track) {
      if (o.frame == k) return &o;
    }
    return nullptr;
  }

  // Normalized-plane reprojection error of X_l in frame k, in units of ransac_threshold.
  double ReprojectionError(const Vector3d& X_l, const Observation& o) const {
    const Vector3d P = T_l_c_[static_cast<std::size_t>(o.frame)].Inverse() * X_l;
    if (!(P.z() > 0.0)) return std::numeric_limits<double>::infinity();
    return (P.hnormalized() - o.xy).norm() / options_.ransac_threshold;
  }

  // The earliest frame l with enough correspondences and parallax to the last frame; sets l_.
  std::optional<PairPose> FindReferencePair() {
    const int last = n_ - 1;
    const std::size_t min_corr = static_cast<std::size_t>(options_.min_correspondences);
    int best_count = 0;
    int best_inliers = 0;
    double best_parallax = 0.0;
    std::vector<std::int64_t> ids;
    std::vector<cv::Point2d> pts_a;
    std::vector<cv::Point2d> pts_b;
    std::vector<Vector3d> f_a;
    std::vector<Vector3d> f_b;
    const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
    for (int l = 0; l < last; ++l) {
      ids.clear();
      pts_a.clear();
      pts_b.clear();
      for (auto& [id, track] : tracks_) {
        const Observation* a = Find(track, l);
        const Observation* b = Find(track, last);
        if (a == nullptr || b == nullptr) continue;
        ids.push_back(id);
        pts_a.emplace_back(a->xy.x(), a->xy.y());
        pts_b.emplace_back(b->xy.x(), b->xy.y());
      }
      best_count = std::max(best_count, static_cast<int>(ids.size()));
      if (ids.size() < min_corr) continue;
      cv::Mat mask;
      const cv::Mat E = cv::findEssentialMat(pts_a, pts_b, K, cv::RANSAC, kRansacConfidence,
                                             options_.ransac_threshold, mask);
      // Degenerate data can give several stacked solutions (3k x 3) or none.
      if (E.rows != 3 || E.cols != 3) continue;
      cv::Mat R_cv;
      cv::Mat t_cv;
      // Cheirality only: OpenCV's default also drops points beyond 50 baselines, which at a
      // short baseline are most of them; a point's parallax reaches the noise threshold only
      // at ~1 / ransac_threshold baselines.
      const int inliers =
          cv::recoverPose(E, pts_a, pts_b, K, R_cv, t_cv, 1.0 / options_.ransac_threshold, mask);
      best_inliers = std::max(best_inliers, inliers);
      if (inliers < options_.min_correspondences) continue;
      PairPose pair;
      f_a.clear();
      f_b.clear();
      for (std::size_t i = 0; i < ids.size(); ++i) {
        if (mask.at<unsigned char>(static_cast<int>(i)) == 0) continue;
        pair.inlier_ids.push_back(ids[i]);
        f_a.push_back(Bearing(Vector2d(pts_a[i].x, pts_a[i].y)));
        f_b.push_back(Bearing(Vector2d(pts_b[i].x, pts_b[i].y)));
      }
      Matrix3d R;
      Vector3d t;
      cv::cv2eigen(R_cv, R);
      cv::cv2eigen(t_cv, t);
      pair.parallax = CompensatedParallax(R, f_a, f_b);
      best_parallax = std::max(best_parallax, pair.parallax);
      if (pair.parallax < options_.min_parallax_rad) continue;
      pair.T_b_a = Pose3(Eigen::Quaterniond(R), t);
      l_ = l;
      return pair;
    }
    std::ostringstream msg;
    msg << "no frame shares at least " << options_.min_correspondences
        << " essential-matrix inliers with mean rotation-compensated parallax >= "
        << options_.min_parallax_rad << " rad with the last frame (most shared features "
        << best_count << ", most inliers " << best_inliers << ", best parallax " << best_parallax
        << " rad of the pairs with enough inliers)";
    pair_failure_ = msg.str();
    return std::nullopt;
  }

  // DLT over the track's inlier observations in registered frames (frame l = world). While the
  // worst reprojection error exceeds kMaxTriangulationError and three or more observations are
  // left, the worst one is flagged as an outlier and the point re-triangulated (with two, the
  // culprit is unknown and the track waits for more registered frames).
  std::optional<Vector3d> TriangulateTrack(Track* track, double min_angle) const {
    std::vector<Observation*> used;
    for (Observation& o : *track) {
      if (o.inlier && registered_[static_cast<std::size_t>(o.frame)]) used.push_back(&o);
    }
    std::vector<BearingObservation> obs;
    while (used.size() >= 2) {
      obs.clear();
      for (const Observation* o : used)
        obs.push_back({T_l_c_[static_cast<std::size_t>(o->frame)], o->xy});
      double max_angle = 0.0;
      const Vector3d ray0 = obs.front().T_w_c.q * obs.front().xy.homogeneous();
      for (std::size_t i = 1; i < obs.size(); ++i) {
        max_angle = std::max(max_angle, Angle(ray0, obs[i].T_w_c.q * obs[i].xy.homogeneous()));
      }
      if (max_angle < min_angle) return std::nullopt;
      const std::optional<Vector3d> X = TriangulateDlt(obs);
      if (!X) return std::nullopt;
      std::size_t worst = 0;
      double worst_error = 0.0;
      for (std::size_t i = 0; i < used.size(); ++i) {
        const double e = ReprojectionError(*X, *used[i]);
        if (e > worst_error) {
          worst_error = e;
          worst = i;
        }
      }
      if (worst_error <= kMaxTriangulationError) return X;
      if (used.size() == 2) return std::nullopt;
      used[worst]->inlier = false;
      used.erase(used.begin() + static_cast<std::ptrdiff_t>(worst));
    }
    return std::nullopt;
  }

  void TriangulateNewTracks() {
    for (auto& [id, track] : tracks_) {
      if (points_.count(id) != 0) continue;
      const std::optional<Vector3d> X = TriangulateTrack(&track, kMinTriangulationAngle);
      if (X) points_[id] = *X;
    }
  }

  // PnP of frame i on the points triangulated so far, started from frame `from`'s pose. Its
  // observations of those points that RANSAC rejects are flagged as outliers.
  bool Register(int i, int from) {
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    std::vector<Observation*> used;
    for (const auto& [id, X] : points_) {
      Observation* o = Find(tracks_.at(id), i);
      if (o == nullptr || !o->inlier) continue;
      object.emplace_back(X.x(), X.y(), X.z());
      image.emplace_back(o->xy.x(), o->xy.y());
      used.push_back(o);
    }
    const int min_inliers = std::min(kMaxMinPnpInliers, options_.min_correspondences);
    std::ostringstream msg;
    msg << "frame " << i << " sees " << object.size() << " triangulated points, PnP needs "
        << min_inliers << " inliers";
    if (static_cast<int>(object.size()) < min_inliers) {
      register_failure_ = msg.str();
      return false;
    }
    PnpOptions pnp;
    pnp.iterations = kPnpIterations;
    pnp.threshold = static_cast<float>(2.0 * options_.ransac_threshold);
    pnp.confidence = kRansacConfidence;
    std::vector<int> inliers;
    Pose3 T_l_c;
    const bool ok = SolvePnpRansac(object, image, &T_l_c_[static_cast<std::size_t>(from)], pnp,
                                   &T_l_c, &inliers);
    if (!ok || static_cast<int>(inliers.size()) < min_inliers) {
      msg << ", got " << inliers.size();
      register_failure_ = msg.str();
      return false;
    }
    for (Observation* o : used) o->inlier = false;
    for (const int k : inliers) used[static_cast<std::size_t>(k)]->inlier = true;
    T_l_c_[static_cast<std::size_t>(i)] = T_l_c;
    registered_[static_cast<std::size_t>(i)] = true;
    return true;
  }

  // Re-classifies every observation of a triangulated point in a registered frame (also those
  // flagged earlier: PnP and DLT judged them against rougher poses) as inlier iff its
  // reprojection error is at most kMaxTriangulationError; drops points left with fewer than two
  // inliers. Returns how many observations changed class.
  int ReclassifyObservations() {
    int changed = 0;
    for (auto it = points_.begin(); it != points_.end();) {
      int inliers = 0;
      for (Observation& o : tracks_.at(it->first)) {
        if (!registered_[static_cast<std::size_t>(o.frame)]) continue;
        const bool inlier = ReprojectionError(it->second, o) <= kMaxTriangulationError;
        changed += inlier != o.inlier ? 1 : 0;
        o.inlier = inlier;
        inliers += inlier ? 1 : 0;
      }
      it = inliers < 2 ? points_.erase(it) : std::next(it);
    }
    return changed;
  }

  std::optional<std::string> BundleAdjust() {
    // Blocks: q_l_c (x y z w) and camera centre c_l per frame, X_l per point.
    std::vector<std::array<double, 4>> q(static_cast<std::size_t>(n_));
    std::vector<std::array<double, 3>> c(static_cast<std::size_t>(n_));
    for (std::size_t k = 0; k < q.size(); ++k) {
      const Eigen::Quaterniond& qk = T_l_c_[k].q;
      q[k] = {qk.x(), qk.y(), qk.z(), qk.w()};
      c[k] = {T_l_c_[k].p.x(), T_l_c_[k].p.y(), T_l_c_[k].p.z()};
    }
    std::map<std::int64_t, std::array<double, 3>> X;
    for (const auto& [id, p] : points_) X[id] = {p.x(), p.y(), p.z()};

    ceres::Problem::Options problem_options;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    ceres::EigenQuaternionManifold quaternion_manifold;
    ceres::SphereManifold<3> sphere_manifold;
    const double inv_sigma = 1.0 / options_.ransac_threshold;
    for (auto& [id, Xp] : X) {
      for (const Observation& o : tracks_.at(id)) {
        if (!o.inlier) continue;
        const std::size_t k = static_cast<std::size_t>(o.frame);
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 4, 3, 3>(
                                     new ReprojectionResidual(o.xy, inv_sigma)),
                                 new ceres::HuberLoss(1.0), q[k].data(), c[k].data(), Xp.data());
      }
    }
    for (std::size_t k = 0; k < q.size(); ++k) {
      if (!problem.HasParameterBlock(q[k].data())) {
        return "frame " + std::to_string(k) + " observes no triangulated point";
      }
      problem.SetManifold(q[k].data(), &quaternion_manifold);
    }
    const std::size_t l = static_cast<std::size_t>(l_);
    problem.SetParameterBlockConstant(q[l].data());
    problem.SetParameterBlockConstant(c[l].data());
    // c_l is the origin, so the sphere keeps |c_last - c_l| = 1.
    problem.SetManifold(c.back().data(), &sphere_manifold);

    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_SCHUR;
    solver_options.max_num_iterations = options_.ba_iterations;
    solver_options.num_threads = 1;
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    if (!summary.IsSolutionUsable()) {
      return "bundle adjustment failed: " + summary.message;
    }
    for (std::size_t k = 0; k < q.size(); ++k) {
      T_l_c_[k] = Pose3(Eigen::Quaterniond(q[k][3], q[k][0], q[k][1], q[k][2]),
                        Vector3d(c[k][0], c[k][1], c[k][2]));
    }
    for (const auto& [id, Xp] : X) points_[id] = Vector3d(Xp[0], Xp[1], Xp[2]);
    return std::nullopt;
  }

  const std::vector<SfmFrame>& frames_;
  const SfmOptions& options_;
  const int n_;
  std::map<std::int64_t, Track> tracks_;
  int l_ = -1;
  std::vector<Pose3> T_l_c_;  // camera poses in frame l's camera frame
  std::vector<bool> registered_;
  std::map<std::int64_t, Vector3d> points_;  // frame l
  std::string pair_failure_;
  std::string register_failure_;
};

}  // namespace

SfmResult SolveMonocularSfm(const std::vector<SfmFrame>& frames, const SfmOptions& options) {
  return MonocularSfm(frames, options).Run();
}

}  // namespace vinsm::backend
