#include "pnp.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace vinsm::backend {

bool SolvePnpRansac(const std::vector<cv::Point3d>& points_r, const std::vector<cv::Point2d>& xy,
                    const Pose3* T_r_c_guess, const PnpOptions& options, Pose3* T_r_c,
                    std::vector<int>* inliers) {
  cv::Mat rvec;
  cv::Mat tvec;
  cv::Mat R_cv;
  if (T_r_c_guess) {
    const Pose3 T_c_r = T_r_c_guess->Inverse();
    cv::eigen2cv(T_c_r.R(), R_cv);
    cv::Rodrigues(R_cv, rvec);
    cv::eigen2cv(T_c_r.p, tvec);
  }
  const bool ok = cv::solvePnPRansac(
      points_r, xy, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rvec, tvec, T_r_c_guess != nullptr,
      options.iterations, options.threshold, options.confidence, *inliers, cv::SOLVEPNP_ITERATIVE);
  if (!ok) return false;
  cv::Rodrigues(rvec, R_cv);
  Eigen::Matrix3d R_c_r;
  Eigen::Vector3d t_c_r;
  cv::cv2eigen(R_cv, R_c_r);
  cv::cv2eigen(tvec, t_c_r);
  *T_r_c = Pose3(Eigen::Quaterniond(R_c_r), t_c_r).Inverse();
  return true;
}

}  // namespace vinsm::backend
