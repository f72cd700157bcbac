#pragma once
// SO(3) helpers used everywhere in trail-odom.
//
// Conventions (DESIGN.md section 3):
//  * Rotations are stored as Eigen::Matrix3d (column-major, 9 doubles).
//  * The one local update used by the solver, the prior, the Jacobians and the tests is the
//    right (body) perturbation   R <- R * Exp(delta),  delta in R^3,
//    and its inverse  delta = Log(R0^T R)  (see boxminus()).
//  * Jr / Jl are the right / left Jacobians of Exp:
//      Exp(phi + d) ~= Exp(phi) Exp(Jr(phi) d),   Exp(phi + d) ~= Exp(Jl(phi) d) Exp(phi).
#include <Eigen/Core>

namespace trail::so3 {

/// Skew-symmetric matrix: hat(a) b = a x b.
Eigen::Matrix3d hat(const Eigen::Vector3d& a);
/// Inverse of hat (reads the skew part; no symmetry check).
Eigen::Vector3d vee(const Eigen::Matrix3d& A);

/// Exponential map, exact to machine precision for all |phi| (Taylor series near 0).
Eigen::Matrix3d Exp(const Eigen::Vector3d& phi);
/// Logarithm map, |result| in [0, pi]; robust near 0 and near pi.
Eigen::Vector3d Log(const Eigen::Matrix3d& R);

/// Right Jacobian of Exp and its inverse.
Eigen::Matrix3d Jr(const Eigen::Vector3d& phi);
Eigen::Matrix3d JrInv(const Eigen::Vector3d& phi);
/// Left Jacobian of Exp and its inverse (Jl(phi) = Jr(-phi)).
Eigen::Matrix3d Jl(const Eigen::Vector3d& phi);
Eigen::Matrix3d JlInv(const Eigen::Vector3d& phi);

/// The local update: R * Exp(delta).
Eigen::Matrix3d boxplus(const Eigen::Matrix3d& R, const Eigen::Vector3d& delta);
/// Inverse of boxplus: Log(R0^T R).
Eigen::Vector3d boxminus(const Eigen::Matrix3d& R, const Eigen::Matrix3d& R0);

/// Projects a nearly orthonormal matrix back onto SO(3) (polar decomposition via SVD).
Eigen::Matrix3d orthonormalize(const Eigen::Matrix3d& R);

}  // namespace trail::so3
