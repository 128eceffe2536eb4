#pragma once

// Shared by the ROS bag fuzz targets: reads one bag file every way the CLI does (info, the
// measurement stream of a rig naming an IMU, a stereo pair and a pose topic, poses, metadata) and
// checks the guarantees: a vinsm::Error naming the bag, or a time-ordered stream of finite IMU
// samples and images of the rig's size.

#include <string>

#include "fuzz_util.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/io/measurement_source.h"

namespace vinsm::fuzz {

/// The rig of the seed bags (written by Ros2BagWriter / RosbagWriter in the seed generator):
/// /imu0, a 4x2 stereo pair on /cam0/image_raw and /cam1/image_raw.
inline RigConfig SeedRig() {
  RigConfig rig;
  rig.imu.topic = "/imu0";
  ModuleCalib m;
  m.id = "front";
  m.type = ModuleType::kStereo;
  m.image_topic = "/cam0/image_raw";
  m.image_topic_right = "/cam1/image_raw";
  m.cam0.width = 4;
  m.cam0.height = 2;
  m.cam1 = m.cam0;
  rig.modules.push_back(m);
  return rig;
}

/// Drains `source`, checking order, finite IMU values and image sizes.
inline void Drain(MeasurementSource* source, const RigConfig& rig) {
  std::int64_t last = 0;
  bool first = true;
  while (const auto m = source->Next()) {
    const std::int64_t t = MeasurementTime(*m);
    FUZZ_CHECK(first || t >= last, "stream out of order");
    first = false;
    last = t;
    if (const auto* s = std::get_if<ImuSample>(&*m)) {
      FUZZ_CHECK(s->gyro.allFinite() && s->accel.allFinite(), "non-finite IMU delivered");
      continue;
    }
    const auto& f = std::get<CameraFrame>(*m);
    const ModuleCalib& mod = rig.modules.at(static_cast<std::size_t>(f.module));
    FUZZ_CHECK(f.image.cols == mod.cam0.width && f.image.rows == mod.cam0.height,
               "frame of the wrong size delivered");
  }
}

}  // namespace vinsm::fuzz
