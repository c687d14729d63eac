// The rigid-body model of the compiled core (Pinocchio). Only rigid_body.cpp includes
// Pinocchio's headers, and it calls the double-precision algorithms that the pin wheel's
// libpinocchio_default instantiates (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION): no other file
// compiles Pinocchio's templates, which is what keeps the build to a few seconds a file.
#pragma once

#include <memory>

#include "coordinator/state.hpp"

namespace forcer {

// X_WT: the tool tip's pose in world (0T6 and the tool, eq. 3.22)
struct ToolPose {
  Mat3 R_WT;
  Vec3 p_W;
};

// The one kinematics pass at q (Puma560.fkine, jacobian and inertia): the tool pose, its
// geometric Jacobian (rows v, w; world axes) and I(q), symmetric
struct ToolKinematics {
  Mat3 R_WT;
  Vec3 p_W;
  Mat6 J, I;
};

class RigidBody {
 public:
  RigidBody();
  ~RigidBody();

  // joints 1..6 about z (in order), their placements in the parent joint's frame and the
  // inertia each carries; then the tool tip's placement in joint 6's frame (allocates)
  void add_joint(const Mat4& X_parent_joint, double mass_kg, const Vec3& com_m,
                 const Mat3& inertia_kg_m2);
  void set_tool(const Mat4& X_joint6_tip, const Vec3& gravity_m_s2, const Vec6& armature_kg_m2);

  Vec6 gravity(const Vec6& q);          // S(q), Pinocchio's generalized gravity
  ToolPose tool_pose(const Vec6& q);    // Pinocchio's forward kinematics
  Mat6 tool_jacobian(const Vec6& q);    // the tool frame's Jacobian, world axes at the tip

  // The CRBA in world axes at q: it leaves the joint placements, the joint Jacobians J_j
  // (world axes, about the world origin) and each subtree's composite inertia in the data,
  // read by the two calls below until the next pass
  ToolKinematics kinematics(const Vec6& q);
  // S(q) from that pass: each joint holds up its subtree, J_j . (Y_subtree (-g))
  Vec6 subtree_gravity() const;
  // Newton-Euler in world axes at q_dd = 0 on that pass's joint Jacobians (each joint axis
  // turns with its body, d/dt J_j = v_j x J_j): J_dot q_d, the tool tip's classical
  // acceleration (p_W the tip), and C(q, q_d), the bodies' forces on each joint axis
  void velocity_terms(const Vec6& qd, const Vec3& p_W, Vec6& Jdot_qd, Vec6& coriolis) const;
  // the friction observer's terms at (q, q_d): I(q) (the CRBA, symmetric) and C(q, q_d),
  // Pinocchio's Coriolis matrix (the one with I_dot = C + C^T), as Puma560.inertia and
  // coriolis_matrix
  void momentum_terms(const Vec6& q, const Vec6& qd, Mat6& I, Mat6& C);

 private:
  struct Model;
  std::unique_ptr<Model> m_;
};

}  // namespace forcer
