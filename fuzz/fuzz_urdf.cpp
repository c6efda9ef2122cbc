// ParseUrdf on arbitrary text (structure only: no mesh files are opened), then the model's
// derived quantities and forward kinematics at the neutral and clamped configurations. Only
// InputError may escape the reader; every other exception, crash or sanitizer report is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/error.h"
#include "fuzz/fuzz_util.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"

IDM_FUZZ_QUIET_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  idm::UrdfLoadOptions options;
  options.load_meshes = false;
  options.allow_missing_meshes = true;
  try {
    const idm::RobotModel model = idm::ParseUrdf(xml, "fuzz.urdf", "/nonexistent", options);
    idm::KinematicsData kd(model);
    const Eigen::VectorXd q0 = model.NeutralQ();
    idm::ForwardKinematics(model, q0, &kd);
    Eigen::VectorXd q = Eigen::VectorXd::Constant(model.num_q(), 1e3);
    idm::ForwardKinematics(model, model.ClampQ(q), &kd);
    for (int l = 0; l < static_cast<int>(model.links().size()); ++l) {
      (void)model.ChainQ(l);
      (void)idm::LinkJacobian(model, kd, l);
    }
  } catch (const idm::InputError&) {
  }
  return 0;
}
