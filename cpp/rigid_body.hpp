// The rigid-body model of the compiled core (Pinocchio); included by the .cpp files that run
// Pinocchio's algorithms only, so the bindings compile without Pinocchio's headers.
#pragma once

#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>

#include "servo_core.hpp"

namespace forcer {

struct RigidBody {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::SE3 X_joint6_tip = pinocchio::SE3::Identity();
  pinocchio::FrameIndex tool_frame = 0;
};

// Puma560.fkine: X_WT, the tool tip's pose in world (0T6 and the tool, eq. 3.22), by
// Pinocchio's forward kinematics
inline pinocchio::SE3 tool_pose(RigidBody& r, const Vec6& q) {
  pinocchio::forwardKinematics(r.model, r.data, q);
  return r.data.oMi[6] * r.X_joint6_tip;
}

}  // namespace forcer
