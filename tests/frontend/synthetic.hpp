#pragma once
// Synthetic point clouds for the frontend tests and benchmark (seeded).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

namespace trail::frontend::testing {

/// Points on the rectangle {o + u a + v b : u in [0,1], v in [0,1]} with normal noise.
inline void addPatch(std::vector<Eigen::Vector3d>* out, const Eigen::Vector3d& o, const Eigen::Vector3d& a,
                     const Eigen::Vector3d& b, int n, double noise, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, noise);
  const Eigen::Vector3d nrm = a.cross(b).normalized();
  for (int i = 0; i < n; ++i) out->push_back(o + U(rng) * a + U(rng) * b + G(rng) * nrm);
}

/// Three orthogonal 6 m x 6 m walls meeting at a box corner: well constrained (d = 0).
inline std::vector<Eigen::Vector3d> boxCorner(int n_per_plane, std::mt19937_64& rng, double noise = 0.005) {
  std::vector<Eigen::Vector3d> p;
  const Eigen::Vector3d o(-3.0, -3.0, -1.0);
  addPatch(&p, o, Eigen::Vector3d(6, 0, 0), Eigen::Vector3d(0, 6, 0), n_per_plane, noise, rng);  // floor
  addPatch(&p, o, Eigen::Vector3d(0, 6, 0), Eigen::Vector3d(0, 0, 6), n_per_plane, noise, rng);  // x wall
  addPatch(&p, o, Eigen::Vector3d(6, 0, 0), Eigen::Vector3d(0, 0, 6), n_per_plane, noise, rng);  // y wall
  return p;
}

/// A tube of radius r along the x axis, x in [-L/2, L/2]: the axis is weak (d = 1).
inline std::vector<Eigen::Vector3d> tube(int n, double r, double L, std::mt19937_64& rng, double noise = 0.005) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, noise);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < n; ++i) {
    const double th = 2.0 * M_PI * U(rng), rr = r + G(rng);
    p.emplace_back((U(rng) - 0.5) * L, rr * std::cos(th), rr * std::sin(th));
  }
  return p;
}

/// A single ground plane z = -1 (d = 2, weak subspace = x, y).
inline std::vector<Eigen::Vector3d> groundPlane(int n, double half, std::mt19937_64& rng, double noise = 0.005) {
  std::vector<Eigen::Vector3d> p;
  addPatch(&p, Eigen::Vector3d(-half, -half, -1.0), Eigen::Vector3d(2 * half, 0, 0), Eigen::Vector3d(0, 2 * half, 0), n,
           noise, rng);
  return p;
}

}  // namespace trail::frontend::testing
