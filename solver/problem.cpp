#include "solver/problem.hpp"

#include <cassert>
#include <cmath>

#include "spline/so3.hpp"

namespace trail::solver {

void Loss::evaluate(double s, double* rho, double* drho) const {
  double r = s, d = 1.0;
  switch (type) {
    case Type::None:
      break;
    case Type::Huber: {
      const double c2 = c * c;
      if (s > c2) {
        const double sq = std::sqrt(s);
        r = 2.0 * c * sq - c2;
        d = c / sq;
      }
      break;
    }
    case Type::Cauchy: {
      const double inv_c2 = 1.0 / (c * c);
      r = std::log1p(s * inv_c2) / inv_c2;
      d = 1.0 / (1.0 + s * inv_c2);
      break;
    }
  }
  if (rho) *rho = r;
  if (drho) *drho = d;
}

void apply_weight(const ResidualWeight& w, double sq, double* cost, double* assembly_weight) {
  const double s = w.weight * sq;
  double rho = s, drho = 1.0;
  if (w.loss.type != Loss::Type::None) w.loss.evaluate(s, &rho, &drho);
  *cost = 0.5 * w.scale * rho;
  *assembly_weight = w.weight * drho * w.scale;
}

BlockId Problem::add_block(BlockKind kind, double* data) {
  auto it = index_.find(data);
  if (it != index_.end()) {
    assert(blocks_[it->second].kind == kind && "memory registered with another block kind");
    return it->second;
  }
  const BlockId id = static_cast<BlockId>(blocks_.size());
  blocks_.push_back({kind, data, false});
  index_.emplace(data, id);
  return id;
}

BlockId Problem::add_rotation_block(Eigen::Matrix3d* R) { return add_block(BlockKind::Rotation, R->data()); }
BlockId Problem::add_vector_block(Eigen::Vector3d* v) { return add_block(BlockKind::Vector, v->data()); }

void Problem::set_fixed(BlockId id, bool fixed) { blocks_[id].fixed = fixed; }

BlockId Problem::find_block(const void* memory) const {
  auto it = index_.find(memory);
  return it == index_.end() ? -1 : it->second;
}

ResidualId Problem::add_residual(std::unique_ptr<ResidualBlock> residual, std::vector<BlockId> blocks,
                                 ResidualWeight w) {
  assert(residual && !blocks.empty());
  for (BlockId b : blocks) {
    (void)b;
    assert(b >= 0 && b < static_cast<BlockId>(blocks_.size()));
  }
  const int dim = residual->dim();
  residuals_.push_back({std::move(residual), std::move(blocks), w, dim});
  return static_cast<ResidualId>(residuals_.size() - 1);
}

ResidualId Problem::add_residual(int dim, std::vector<BlockId> blocks, FunctionResidual::Fn fn,
                                 ResidualWeight w) {
  return add_residual(std::make_unique<FunctionResidual>(dim, std::move(fn)), std::move(blocks), w);
}

double Problem::evaluate_cost(int* num_failed) const {
  double cost = 0;
  int failed = 0;
  std::vector<double> r;
  for (const Residual& res : residuals_) {
    r.resize(res.dim);
    if (!res.block->evaluate(r.data(), nullptr)) {
      ++failed;
      continue;
    }
    double sq = 0;
    for (double x : r) sq += x * x;
    double c, w;
    apply_weight(res.weight, sq, &c, &w);
    cost += c;
  }
  if (num_failed) *num_failed = failed;
  return cost;
}

void Problem::plus(BlockId id, const double* delta) const {
  const Block& b = blocks_[id];
  const Eigen::Map<const Eigen::Vector3d> d(delta);
  if (b.kind == BlockKind::Rotation) {
    Eigen::Map<Eigen::Matrix3d> R(b.data);
    R = so3::boxplus(Eigen::Matrix3d(R), d);
  } else {
    Eigen::Map<Eigen::Vector3d> v(b.data);
    v += d;
  }
}

}  // namespace trail::solver
