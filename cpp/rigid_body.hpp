// The rigid-body model of the compiled core (Pinocchio); included by the .cpp files that run
// Pinocchio's algorithms only, so the bindings compile without Pinocchio's headers.
#pragma once

#include <pinocchio/multibody.hpp>

#include "servo_core.hpp"

namespace forcer {

struct RigidBody {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::SE3 X_joint6_tip = pinocchio::SE3::Identity();
  pinocchio::FrameIndex tool_frame = 0;
};

}  // namespace forcer
