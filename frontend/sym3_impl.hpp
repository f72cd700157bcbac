#pragma once
// Internal: the eigen-decomposition the scan normals need of each 3 x 3 neighbour covariance
// (all three eigenvalues, the eigenvector of the smallest), without the trigonometric
// closed form: a PCA fit per normal candidate made that closed form (acos, sincos and all
// three eigenvectors) a quarter of the normals' time. Not part of the public API.
#include <Eigen/Core>

namespace trail::frontend::detail {

struct SmallestEigen {
  Eigen::Vector3d lambda = Eigen::Vector3d::Zero();  ///< ascending, clamped at >= 0
  Eigen::Vector3d n = Eigen::Vector3d::Zero();       ///< unit eigenvector of lambda(0)
};

/// Eigenvalues of the symmetric positive semi-definite C (only its upper triangle is read):
/// the smallest by Newton's method on the characteristic cubic from 0 (the cubic is concave
/// and increasing below its smallest root, so the iterates approach it from below without
/// overshooting), the other two from the quadratic that remains.
Eigen::Vector3d eigenvaluesSym3(const Eigen::Matrix3d& C);

/// eigenvaluesSym3 and the eigenvector of the smallest eigenvalue: the largest cross product
/// of two rows of C - lambda_0 I. When lambda_0 is (nearly) repeated that eigenvector is not
/// determined by the rows and Eigen's SelfAdjointEigenSolver gives it instead.
SmallestEigen smallestEigenSym3(const Eigen::Matrix3d& C);

/// The eigenvector step alone, for eigenvalues `lambda` already from eigenvaluesSym3(C).
Eigen::Vector3d smallestEigenvectorSym3(const Eigen::Matrix3d& C, const Eigen::Vector3d& lambda);

}  // namespace trail::frontend::detail
