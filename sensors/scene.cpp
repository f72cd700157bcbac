#include "sensors/scene.hpp"
// Scene geometry: primitives, analytic ray casting, the BVH and distances to surfaces. The
// YAML format, presets and PLY export are in scene_io.cpp.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace trail::sensors {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d face_ray(const Eigen::Vector3d& n, const Eigen::Vector3d& dir) {
  return n.dot(dir) > 0.0 ? Eigen::Vector3d(-n) : n;
}

// Roots of a t^2 + b t + c = 0 in ascending order; false when none are real.
bool solve_quadratic(double a, double b, double c, double* t0, double* t1) {
  if (std::abs(a) < 1e-300) return false;
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return false;
  // Numerically stable form.
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r0 = q / a;
  double r1 = q != 0.0 ? c / q : r0;
  if (r0 > r1) std::swap(r0, r1);
  *t0 = r0;
  *t1 = r1;
  return true;
}

bool hit_plane(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
               double t_min, double t_max, Hit* hit) {
  const double denom = p.normal.dot(d);
  if (std::abs(denom) < 1e-12) return false;
  const double t = (p.offset - p.normal.dot(o)) / denom;
  if (!(t > t_min && t < t_max)) return false;
  hit->t = t;
  hit->normal = face_ray(p.normal, d);
  hit->planar = true;
  return true;
}

bool hit_box(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
             double t_min, double t_max, Hit* hit) {
  const double c = std::cos(p.yaw), s = std::sin(p.yaw);
  const Eigen::Vector3d w = o - p.center;
  // Local frame: x_l = Rz(yaw)^T (x - center).
  const Eigen::Vector3d ol(c * w.x() + s * w.y(), -s * w.x() + c * w.y(), w.z());
  const Eigen::Vector3d dl(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
  double t_near = -kInf, t_far = kInf;
  int ax_near = -1, ax_far = -1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(dl[i]) < 1e-300) {
      if (std::abs(ol[i]) > p.half[i]) return false;
      continue;
    }
    double ta = (-p.half[i] - ol[i]) / dl[i];
    double tb = (p.half[i] - ol[i]) / dl[i];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t_near) { t_near = ta; ax_near = i; }
    if (tb < t_far) { t_far = tb; ax_far = i; }
  }
  if (t_near > t_far) return false;
  double t;
  int ax;
  if (t_near > t_min && t_near < t_max) {
    t = t_near;
    ax = ax_near;
  } else if (t_far > t_min && t_far < t_max) {
    t = t_far;
    ax = ax_far;
  } else {
    return false;
  }
  if (ax < 0) return false;
  Eigen::Vector3d nl = Eigen::Vector3d::Zero();
  nl[ax] = 1.0;
  const Eigen::Vector3d n(c * nl.x() - s * nl.y(), s * nl.x() + c * nl.y(), nl.z());
  hit->t = t;
  hit->normal = face_ray(n, d);
  hit->planar = true;
  return true;
}

// Infinite cylinder around the line (base, axis); returns both roots.
bool cylinder_roots(const Eigen::Vector3d& base, const Eigen::Vector3d& axis, double r,
                    const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t0, double* t1) {
  const Eigen::Vector3d w = o - base;
  const Eigen::Vector3d dp = d - d.dot(axis) * axis;
  const Eigen::Vector3d wp = w - w.dot(axis) * axis;
  return solve_quadratic(dp.squaredNorm(), 2.0 * dp.dot(wp), wp.squaredNorm() - r * r, t0, t1);
}

Eigen::Vector3d radial_normal(const Eigen::Vector3d& base, const Eigen::Vector3d& axis,
                              const Eigen::Vector3d& x) {
  const Eigen::Vector3d w = x - base;
  return (w - w.dot(axis) * axis).normalized();
}

bool hit_cylinder(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                  double t_min, double t_max, Hit* hit) {
  double best = t_max;
  Eigen::Vector3d n_best;
  bool found = false;
  double r0, r1;
  if (cylinder_roots(p.center, p.axis, p.radius, o, d, &r0, &r1)) {
    for (double t : {r0, r1}) {
      if (!(t > t_min && t < best)) continue;
      const Eigen::Vector3d x = o + t * d;
      const double h = (x - p.center).dot(p.axis);
      if (h < 0.0 || h > p.height) continue;
      best = t;
      n_best = radial_normal(p.center, p.axis, x);
      found = true;
    }
  }
  const double da = d.dot(p.axis);
  if (std::abs(da) > 1e-12) {
    for (double h : {0.0, p.height}) {
      const double t = (h - (o - p.center).dot(p.axis)) / da;
      if (!(t > t_min && t < best)) continue;
      const Eigen::Vector3d w = o + t * d - p.center;
      if ((w - w.dot(p.axis) * p.axis).squaredNorm() > p.radius * p.radius) continue;
      best = t;
      n_best = p.axis;
      found = true;
    }
  }
  if (!found) return false;
  hit->t = best;
  hit->normal = face_ray(n_best, d);
  hit->planar = false;
  return true;
}

bool hit_sphere(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                double t_min, double t_max, Hit* hit) {
  const Eigen::Vector3d w = o - p.center;
  double r0, r1;
  if (!solve_quadratic(1.0, 2.0 * w.dot(d), w.squaredNorm() - p.radius * p.radius, &r0, &r1))
    return false;
  double t;
  if (r0 > t_min && r0 < t_max) t = r0;
  else if (r1 > t_min && r1 < t_max) t = r1;
  else return false;
  hit->t = t;
  hit->normal = face_ray((o + t * d - p.center).normalized(), d);
  hit->planar = false;
  return true;
}

bool hit_tube(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
              double t_min, double t_max, Hit* hit) {
  double r0, r1;
  if (!cylinder_roots(p.center, p.axis, p.radius, o, d, &r0, &r1)) return false;
  for (double t : {r0, r1}) {
    if (!(t > t_min && t < t_max)) continue;
    const Eigen::Vector3d x = o + t * d;
    if (p.clip0.dot(x - p.center) < 0.0 || p.clip1.dot(x - p.end) > 0.0) continue;
    hit->t = t;
    hit->normal = face_ray(radial_normal(p.center, p.axis, x), d);
    hit->planar = false;
    return true;
  }
  return false;
}

void bounds(const Primitive& p, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  switch (p.type) {
    case PrimitiveType::kBox: {
      const double c = std::abs(std::cos(p.yaw)), s = std::abs(std::sin(p.yaw));
      const Eigen::Vector3d e(c * p.half.x() + s * p.half.y(), s * p.half.x() + c * p.half.y(),
                              p.half.z());
      *lo = p.center - e;
      *hi = p.center + e;
      break;
    }
    case PrimitiveType::kCylinder: {
      const Eigen::Vector3d top = p.center + p.height * p.axis;
      const Eigen::Vector3d r = Eigen::Vector3d::Constant(p.radius);
      *lo = p.center.cwiseMin(top) - r;
      *hi = p.center.cwiseMax(top) + r;
      break;
    }
    case PrimitiveType::kSphere:
      *lo = p.center - Eigen::Vector3d::Constant(p.radius);
      *hi = p.center + Eigen::Vector3d::Constant(p.radius);
      break;
    case PrimitiveType::kTubeSegment: {
      // Mitre cuts reach beyond the end points on the outer side of a bend; 2 r covers
      // bends up to ~120 deg between segments.
      const Eigen::Vector3d r = Eigen::Vector3d::Constant(2.0 * p.radius);
      *lo = p.center.cwiseMin(p.end) - r;
      *hi = p.center.cwiseMax(p.end) + r;
      break;
    }
    case PrimitiveType::kPlane:
      *lo = Eigen::Vector3d::Constant(-kInf);
      *hi = Eigen::Vector3d::Constant(kInf);
      break;
  }
}

bool ray_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& o,
             const Eigen::Vector3d& inv_d, double t_min, double t_max) {
  for (int i = 0; i < 3; ++i) {
    double ta = (lo[i] - o[i]) * inv_d[i];
    double tb = (hi[i] - o[i]) * inv_d[i];
    if (ta > tb) std::swap(ta, tb);
    // NaN (0 * inf) keeps the interval: comparisons with NaN are false.
    if (ta > t_min) t_min = ta;
    if (tb < t_max) t_max = tb;
    if (t_min > t_max) return false;
  }
  return true;
}

}  // namespace

Eigen::Vector3d Motion::offset(double t) const {
  if (!enabled) return Eigen::Vector3d::Zero();
  return axis * amplitude_m * std::sin(2.0 * kPi * t / period_s + phase_rad);
}

Eigen::Vector3d Motion::velocity(double t) const {
  if (!enabled) return Eigen::Vector3d::Zero();
  const double w = 2.0 * kPi / period_s;
  return axis * amplitude_m * w * std::cos(w * t + phase_rad);
}

bool intersect(const Primitive& prim, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
               double t_min, double t_max, double time, Hit* hit) {
  const Eigen::Vector3d o = prim.motion.enabled ? Eigen::Vector3d(origin - prim.motion.offset(time))
                                                : origin;
  bool ok = false;
  switch (prim.type) {
    case PrimitiveType::kPlane: ok = hit_plane(prim, o, dir, t_min, t_max, hit); break;
    case PrimitiveType::kBox: ok = hit_box(prim, o, dir, t_min, t_max, hit); break;
    case PrimitiveType::kCylinder: ok = hit_cylinder(prim, o, dir, t_min, t_max, hit); break;
    case PrimitiveType::kSphere: ok = hit_sphere(prim, o, dir, t_min, t_max, hit); break;
    case PrimitiveType::kTubeSegment: ok = hit_tube(prim, o, dir, t_min, t_max, hit); break;
  }
  if (ok) hit->point = origin + hit->t * dir;
  return ok;
}

void Scene::add(const Primitive& prim) { prims_.push_back(prim); }

void Scene::finalize() {
  unbounded_.clear();
  moving_.clear();
  bvh_prims_.clear();
  nodes_.clear();
  prim_lo_.assign(prims_.size(), Eigen::Vector3d::Zero());
  prim_hi_.assign(prims_.size(), Eigen::Vector3d::Zero());
  for (int i = 0; i < static_cast<int>(prims_.size()); ++i) {
    const Primitive& p = prims_[i];
    bounds(p, &prim_lo_[i], &prim_hi_[i]);
    if (p.motion.enabled) moving_.push_back(i);
    else if (p.type == PrimitiveType::kPlane) unbounded_.push_back(i);
    else bvh_prims_.push_back(i);
  }
  if (!bvh_prims_.empty()) build(0, static_cast<int>(bvh_prims_.size()), 0);
}

int Scene::build(int first, int count, int depth) {
  Node node;
  node.lo = Eigen::Vector3d::Constant(kInf);
  node.hi = Eigen::Vector3d::Constant(-kInf);
  for (int i = first; i < first + count; ++i) {
    node.lo = node.lo.cwiseMin(prim_lo_[bvh_prims_[i]]);
    node.hi = node.hi.cwiseMax(prim_hi_[bvh_prims_[i]]);
  }
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(node);
  if (count <= 2 || depth > 40) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  // Median split on the longest axis of the centroid box.
  Eigen::Vector3d clo = Eigen::Vector3d::Constant(kInf), chi = Eigen::Vector3d::Constant(-kInf);
  for (int i = first; i < first + count; ++i) {
    const Eigen::Vector3d c = 0.5 * (prim_lo_[bvh_prims_[i]] + prim_hi_[bvh_prims_[i]]);
    clo = clo.cwiseMin(c);
    chi = chi.cwiseMax(c);
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const int mid = first + count / 2;
  std::nth_element(bvh_prims_.begin() + first, bvh_prims_.begin() + mid,
                   bvh_prims_.begin() + first + count, [&](int a, int b) {
                     const double ca = prim_lo_[a][axis] + prim_hi_[a][axis];
                     const double cb = prim_lo_[b][axis] + prim_hi_[b][axis];
                     return ca != cb ? ca < cb : a < b;
                   });
  const int left = build(first, mid - first, depth + 1);
  const int right = build(mid, first + count - mid, depth + 1);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

bool Scene::cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                 double t_max, double time, bool include_moving, Hit* hit) const {
  double best = t_max;
  Hit h;
  bool found = false;
  auto test = [&](int i) {
    if (intersect(prims_[i], origin, dir, t_min, best, time, &h)) {
      h.primitive = i;
      best = h.t;
      *hit = h;
      found = true;
    }
  };
  for (int i : unbounded_) test(i);
  if (include_moving)
    for (int i : moving_) test(i);
  if (!nodes_.empty()) {
    const Eigen::Vector3d inv_d = dir.cwiseInverse();
    int stack[96];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& n = nodes_[stack[--top]];
      if (!ray_box(n.lo, n.hi, origin, inv_d, t_min, best)) continue;
      if (n.left < 0) {
        for (int k = n.first; k < n.first + n.count; ++k) test(bvh_prims_[k]);
      } else if (top < 94) {
        stack[top++] = n.right;
        stack[top++] = n.left;
      }
    }
  }
  return found;
}

double Scene::distance_to_surface(const Eigen::Vector3d& x, bool include_moving,
                                  double time) const {
  double best = kInf;
  for (const Primitive& p : prims_) {
    if (p.motion.enabled && !include_moving) continue;
    const Eigen::Vector3d q = p.motion.enabled ? Eigen::Vector3d(x - p.motion.offset(time)) : x;
    double dist = kInf;
    switch (p.type) {
      case PrimitiveType::kPlane: dist = std::abs(p.normal.dot(q) - p.offset); break;
      case PrimitiveType::kSphere: dist = std::abs((q - p.center).norm() - p.radius); break;
      case PrimitiveType::kBox: {
        const double c = std::cos(p.yaw), s = std::sin(p.yaw);
        const Eigen::Vector3d w = q - p.center;
        const Eigen::Vector3d l(std::abs(c * w.x() + s * w.y()), std::abs(-s * w.x() + c * w.y()),
                                std::abs(w.z()));
        const Eigen::Vector3d e = l - p.half;
        if (e.maxCoeff() <= 0.0) dist = -e.maxCoeff();
        else dist = e.cwiseMax(0.0).norm();
        break;
      }
      case PrimitiveType::kCylinder: {
        const Eigen::Vector3d w = q - p.center;
        const double h = w.dot(p.axis);
        const double rho = (w - h * p.axis).norm();
        const double er = rho - p.radius;
        const double eh = std::max(-h, h - p.height);
        if (er <= 0.0 && eh <= 0.0) dist = std::min(-er, -eh);
        else dist = std::hypot(std::max(er, 0.0), std::max(eh, 0.0));
        break;
      }
      case PrimitiveType::kTubeSegment: {
        if (p.clip0.dot(q - p.center) < -1e-9 || p.clip1.dot(q - p.end) > 1e-9) break;
        const Eigen::Vector3d w = q - p.center;
        dist = std::abs((w - w.dot(p.axis) * p.axis).norm() - p.radius);
        break;
      }
    }
    best = std::min(best, dist);
  }
  return best;
}

}  // namespace trail::sensors
