// The rigid-body model of the compiled core; see rigid_body.hpp. Every algorithm is called
// with the argument types libpinocchio_default instantiates (a configuration as
// Eigen::Ref<const Eigen::VectorXd>, a Jacobian as a 6 x n matrix), so the calls link to the
// library instead of instantiating here.
#include "coordinator/rigid_body.hpp"

#include <stdexcept>
#include <string>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

namespace forcer {

namespace {
using Configuration = Eigen::Ref<const Eigen::VectorXd>;
}  // namespace

struct RigidBody::Model {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::SE3 X_joint6_tip = pinocchio::SE3::Identity();
  pinocchio::FrameIndex tool_frame = 0;
  pinocchio::Data::Matrix6x J;  // the library's Jacobian type, sized by set_tool
};

RigidBody::RigidBody() : m_(std::make_unique<Model>()) {}
RigidBody::~RigidBody() = default;

void RigidBody::add_joint(const Mat4& X_parent_joint, double mass_kg, const Vec3& com_m,
                          const Mat3& inertia_kg_m2) {
  pinocchio::Model& model = m_->model;
  if (model.njoints > 6) throw std::invalid_argument("the arm has six joints");
  const pinocchio::SE3 placement(X_parent_joint.topLeftCorner<3, 3>(),
                                 X_parent_joint.topRightCorner<3, 1>());
  const auto parent = static_cast<pinocchio::JointIndex>(model.njoints - 1);
  const auto joint = model.addJoint(parent, pinocchio::JointModelRZ(), placement,
                                    "joint" + std::to_string(model.njoints));
  model.inertias[joint] = pinocchio::Inertia(mass_kg, com_m, inertia_kg_m2);
}

void RigidBody::set_tool(const Mat4& X_joint6_tip, const Vec3& gravity_m_s2,
                         const Vec6& armature_kg_m2) {
  Model& m = *m_;
  if (m.model.njoints != 7) throw std::invalid_argument("add the six joints before the tool");
  m.X_joint6_tip = pinocchio::SE3(X_joint6_tip.topLeftCorner<3, 3>(),
                                  X_joint6_tip.topRightCorner<3, 1>());
  m.tool_frame =
      m.model.addFrame(pinocchio::Frame("tool_tip", 6, m.X_joint6_tip, pinocchio::OP_FRAME));
  m.model.gravity = pinocchio::Motion(gravity_m_s2, Vec3::Zero());
  m.model.armature = armature_kg_m2;
  m.data = pinocchio::Data(m.model);
  m.J = pinocchio::Data::Matrix6x::Zero(6, m.model.nv);
}

Vec6 RigidBody::gravity(const Vec6& q) {
  return pinocchio::computeGeneralizedGravity(m_->model, m_->data, Configuration(q));
}

ToolPose RigidBody::tool_pose(const Vec6& q) {
  pinocchio::forwardKinematics(m_->model, m_->data, Configuration(q));
  const pinocchio::SE3 X_WT = m_->data.oMi[6] * m_->X_joint6_tip;
  return {X_WT.rotation(), X_WT.translation()};
}

Mat6 RigidBody::tool_jacobian(const Vec6& q) {
  Model& m = *m_;
  pinocchio::computeJointJacobians(m.model, m.data, Configuration(q));
  m.J.setZero();
  pinocchio::getFrameJacobian(m.model, m.data, m.tool_frame, pinocchio::LOCAL_WORLD_ALIGNED, m.J);
  return m.J;
}

ToolKinematics RigidBody::kinematics(const Vec6& q) {
  Model& m = *m_;
  pinocchio::crba(m.model, m.data, Configuration(q), pinocchio::Convention::WORLD);
  const pinocchio::SE3 X_WT = m.data.oMi[6] * m.X_joint6_tip;
  ToolKinematics k;
  k.R_WT = X_WT.rotation();
  k.p_W = X_WT.translation();
  m.J.setZero();
  pinocchio::getFrameJacobian(m.model, m.data, 6, m.X_joint6_tip, pinocchio::LOCAL_WORLD_ALIGNED,
                              m.J);
  k.J = m.J;
  const Mat6 upper = m.data.M;
  k.I = Mat6(upper.triangularView<Eigen::Upper>()) +
        Mat6(upper.triangularView<Eigen::StrictlyUpper>()).transpose();
  return k;
}

void RigidBody::momentum_terms(const Vec6& q, const Vec6& qd, Mat6& I, Mat6& C) {
  Model& m = *m_;
  const Mat6 upper = pinocchio::crba(m.model, m.data, Configuration(q));
  I = Mat6(upper.triangularView<Eigen::Upper>()) +
      Mat6(upper.triangularView<Eigen::StrictlyUpper>()).transpose();
  C = pinocchio::computeCoriolisMatrix(m.model, m.data, Configuration(q), Configuration(qd));
}

Vec6 RigidBody::subtree_gravity() const {
  const pinocchio::Data& data = m_->data;
  const pinocchio::Motion up = -m_->model.gravity;
  Vec6 S;
  for (int j = 0; j < 6; ++j) S[j] = pinocchio::Motion(data.J.col(j)).dot(data.oYcrb[j + 1] * up);
  return S;
}

void RigidBody::velocity_terms(const Vec6& qd, const Vec3& p_W, Vec6& Jdot_qd,
                               Vec6& coriolis) const {
  const pinocchio::Model& model = m_->model;
  const pinocchio::Data& data = m_->data;
  // the body twists v_j and accelerations a_j
  pinocchio::Motion twist[6], acceleration[6];
  pinocchio::Motion vj = pinocchio::Motion::Zero(), aj = pinocchio::Motion::Zero();
  for (int j = 0; j < 6; ++j) {
    const pinocchio::Motion joint(Vec6(data.J.col(j) * qd[j]));
    vj += joint;
    aj += vj.cross(joint);
    twist[j] = vj;
    acceleration[j] = aj;
  }
  const Vec3 w6 = twist[5].angular();
  Jdot_qd << acceleration[5].linear() + acceleration[5].angular().cross(p_W) +
                 w6.cross(twist[5].linear() + w6.cross(p_W)),
      acceleration[5].angular();
  // summed from the tip inwards
  pinocchio::Force f = pinocchio::Force::Zero();
  for (int j = 5; j >= 0; --j) {
    const pinocchio::Inertia Y = data.oMi[j + 1].act(model.inertias[j + 1]);
    f += Y * acceleration[j] + twist[j].cross(Y * twist[j]);
    coriolis[j] = pinocchio::Motion(data.J.col(j)).dot(f);
  }
}

}  // namespace forcer
