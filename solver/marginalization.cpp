#include "solver/marginalization.hpp"

#include <optional>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "spline/so3.hpp"

namespace trail::solver {

struct MarginalizationAccess {
  static void set(PriorFactor* p, std::vector<PriorFactor::KeptBlock> blocks, Eigen::MatrixXd J,
                  Eigen::VectorXd r0, int clamped) {
    p->blocks_ = std::move(blocks);
    p->H_ = J.transpose() * J;
    p->b_ = J.transpose() * r0;
    p->J_ = std::move(J);
    p->r0_ = std::move(r0);
    p->num_clamped_ = clamped;
  }
};

bool PriorFactor::evaluate(double* residual, double* jacobian) const {
  const int m = dim();
  const int n = 3 * static_cast<int>(blocks_.size());
  // Per-thread scratch: no heap allocation once it has grown (evaluation may run on any of
  // the solver's threads).
  thread_local std::vector<double> dx_buf;
  thread_local std::vector<Eigen::Matrix3d> jr_inv;
  if (dx_buf.size() < static_cast<std::size_t>(n)) dx_buf.resize(static_cast<std::size_t>(n));
  Eigen::Map<Eigen::VectorXd> dx(dx_buf.data(), n);
  if (jacobian) jr_inv.resize(blocks_.size());
  for (std::size_t i = 0; i < blocks_.size(); ++i) {
    const KeptBlock& b = blocks_[i];
    if (b.kind == BlockKind::Rotation) {
      const Eigen::Map<const Eigen::Matrix3d> R(b.data);
      const Eigen::Vector3d d = so3::boxminus(Eigen::Matrix3d(R), b.R0);
      dx.segment<3>(3 * i) = d;
      if (jacobian) jr_inv[i] = so3::JrInv(d);
    } else {
      dx.segment<3>(3 * i) = Eigen::Map<const Eigen::Vector3d>(b.data) - b.v0;
    }
  }
  Eigen::Map<Eigen::VectorXd> res(residual, m);
  res = r0_;
  res.noalias() += J_ * dx;  // noalias: no temporary for the product
  if (jacobian) {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Jout(jacobian, m, n);
    for (std::size_t i = 0; i < blocks_.size(); ++i) {
      if (blocks_[i].kind == BlockKind::Rotation)
        Jout.middleCols<3>(3 * i).noalias() = J_.middleCols<3>(3 * i) * jr_inv[i];
      else
        Jout.middleCols<3>(3 * i) = J_.middleCols<3>(3 * i);
    }
  }
  return true;
}

ResidualId PriorFactor::add_to(Problem& problem) const {
  if (empty() || dim() == 0) return -1;
  std::vector<BlockId> ids;
  for (const KeptBlock& b : blocks_) {
    ids.push_back(b.kind == BlockKind::Rotation
                      ? problem.add_rotation_block(reinterpret_cast<Eigen::Matrix3d*>(b.data))
                      : problem.add_vector_block(reinterpret_cast<Eigen::Vector3d*>(b.data)));
  }
  return problem.add_residual(std::make_unique<PriorFactor>(*this), std::move(ids), ResidualWeight(1.0));
}

void PriorFactor::rebind(const std::vector<double*>& data) {
  for (std::size_t i = 0; i < blocks_.size() && i < data.size(); ++i) blocks_[i].data = data[i];
}

int PriorFactor::index_of(const void* data) const {
  for (std::size_t i = 0; i < blocks_.size(); ++i)
    if (blocks_[i].data == data) return static_cast<int>(i);
  return -1;
}

PriorFactor marginalize(const Problem& problem, const std::vector<BlockId>& remove,
                        const MarginalizationOptions& options, MarginalizationResult* result,
                        const Linearization* at_current_state) {
  const auto t0 = std::chrono::steady_clock::now();
  MarginalizationResult local;
  MarginalizationResult& res = result ? *result : local;
  res = {};
  const int nb = static_cast<int>(problem.num_blocks());
  const int nr = static_cast<int>(problem.num_residuals());

  std::vector<char> removed(nb, 0);
  for (BlockId b : remove)
    if (b >= 0 && b < nb && !problem.is_fixed(b)) removed[b] = 1;

  std::vector<int> used;
  for (int i = 0; i < nr; ++i) {
    bool touches = false;
    for (BlockId b : problem.residual_blocks(i)) touches |= removed[b] != 0;
    if (options.use_all_residuals || touches) used.push_back(i);
  }
  // Column index: removed blocks first, then kept (each in BlockId order).
  std::vector<int> col(nb, -1);
  std::vector<char> kept(nb, 0);
  for (int i : used)
    for (BlockId b : problem.residual_blocks(i))
      if (!problem.is_fixed(b) && !removed[b]) kept[b] = 1;
  int m = 0, k = 0;
  for (int b = 0; b < nb; ++b)
    if (removed[b]) col[b] = 3 * m++;
  std::vector<PriorFactor::KeptBlock> kept_blocks;
  for (int b = 0; b < nb; ++b) {
    if (!kept[b]) continue;
    col[b] = 3 * (m + k++);
    PriorFactor::KeptBlock kb;
    kb.kind = problem.block_kind(b);
    kb.data = problem.block_data(b);
    kb.R0.setIdentity();
    kb.v0.setZero();
    if (kb.kind == BlockKind::Rotation)
      kb.R0 = Eigen::Map<const Eigen::Matrix3d>(kb.data);
    else
      kb.v0 = Eigen::Map<const Eigen::Vector3d>(kb.data);
    kept_blocks.push_back(kb);
  }
  const int nm = 3 * m, nk = 3 * k, n = nm + nk;
  res.num_removed_dof = nm;
  res.num_kept_dof = nk;

  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  std::vector<double> r, J;
  Eigen::MatrixXd JtJ;
  Eigen::VectorXd Jtr;
  // H(col a, col b) += M(3a.., 3b..) and g(col a) += v(3a..) for one residual's blocks.
  auto scatter = [&](const BlockSpan& blocks, const Eigen::MatrixXd& M,
                     const Eigen::VectorXd& v) {
    for (std::size_t a = 0; a < blocks.size(); ++a) {
      const int ca = col[blocks[a]];
      if (ca < 0) continue;
      g.segment<3>(ca) += v.segment<3>(3 * a);
      for (std::size_t b = 0; b < blocks.size(); ++b) {
        const int cb = col[blocks[b]];
        if (cb < 0) continue;
        H.block<3, 3>(ca, cb) += M.block<3, 3>(3 * a, 3 * b);
      }
    }
  };
  // Consecutive one-dimensional residuals on one block list (LiDAR points of one segment):
  // their rows are stacked and summed with one product, then scattered once.
  struct {
    std::optional<BlockSpan> blocks;  // a view into the problem's block list
    int cols = 0;
    std::vector<double> J, WJ, r;
  } run;
  auto flush_run = [&]() {
    if (!run.blocks || run.r.empty()) return;
    const int n = static_cast<int>(run.r.size());
    const Eigen::Map<const RowMat> Jr(run.J.data(), n, run.cols);
    const Eigen::Map<const RowMat> WJr(run.WJ.data(), n, run.cols);
    const Eigen::Map<const Eigen::VectorXd> rr(run.r.data(), n);
    JtJ.noalias() = Jr.transpose() * WJr;
    Jtr.noalias() = WJr.transpose() * rr;
    scatter(*run.blocks, JtJ, Jtr);
    run.blocks.reset();
    run.J.clear();
    run.WJ.clear();
    run.r.clear();
  };
  const Linearization* lin =
      at_current_state && at_current_state->problem == &problem ? at_current_state : nullptr;
  for (int i : used) {
    const auto& blocks = problem.residual_blocks(i);
    const int dim = problem.residual_dim(i);
    const int cols = 3 * static_cast<int>(blocks.size());
    // The residual and Jacobian: views into the solver's evaluation, or evaluated here.
    double W = 0.0;
    const double* rp = nullptr;
    const double* Jp = nullptr;
    if (lin) {
      if (!lin->ok[i]) {
        ++res.num_failed;
        continue;
      }
      rp = lin->r + lin->r_offset[i];
      Jp = lin->J + lin->J_offset[i];
      W = lin->w[i];
    } else {
      r.assign(dim, 0.0);
      J.assign(static_cast<std::size_t>(dim) * cols, 0.0);
      if (!problem.residual(i).evaluate(r.data(), J.data())) {
        ++res.num_failed;
        continue;
      }
      const double sq = Eigen::Map<const Eigen::VectorXd>(r.data(), dim).squaredNorm();
      if (!std::isfinite(sq)) {
        ++res.num_failed;
        continue;
      }
      double cost;
      apply_weight(problem.weight(i), sq, &cost, &W);
      rp = r.data();
      Jp = J.data();
    }
    const Eigen::Map<const Eigen::VectorXd> rv(rp, dim);
    ++res.num_residuals_used;
    if (dim == 1) {  // join the run of one-dimensional residuals on this block list
      if (!run.blocks || *run.blocks != blocks) {
        flush_run();
        run.blocks = blocks;
        run.cols = cols;
      }
      run.J.insert(run.J.end(), Jp, Jp + cols);
      for (int c = 0; c < cols; ++c) run.WJ.push_back(W * Jp[c]);
      run.r.push_back(rp[0]);
      continue;
    }
    const Eigen::Map<const RowMat> Jm(Jp, dim, cols);
    JtJ.noalias() = W * Jm.transpose() * Jm;
    Jtr.noalias() = W * Jm.transpose() * rv;
    scatter(blocks, JtJ, Jtr);
  }
  flush_run();

  // Schur complement with a pseudo-inverse of H_mm (guards a rank-deficient removed part).
  Eigen::MatrixXd Hs;
  Eigen::VectorXd bs;
  if (nm > 0) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(H.topLeftCorner(nm, nm));
    if (es.info() != Eigen::Success) {
      res.message = "eigen-decomposition of the removed block failed";
      return {};
    }
    const Eigen::VectorXd l = es.eigenvalues();
    const double lmax = std::max(0.0, l.maxCoeff());
    Eigen::VectorXd linv(nm);
    for (int i = 0; i < nm; ++i) linv(i) = l(i) > options.eigenvalue_epsilon * lmax ? 1.0 / l(i) : 0.0;
    const Eigen::MatrixXd Hmm_inv = es.eigenvectors() * linv.asDiagonal() * es.eigenvectors().transpose();
    const Eigen::MatrixXd Hkm = H.bottomLeftCorner(nk, nm);
    Hs = H.bottomRightCorner(nk, nk) - Hkm * Hmm_inv * Hkm.transpose();
    bs = g.tail(nk) - Hkm * (Hmm_inv * g.head(nm));
  } else {
    Hs = H.bottomRightCorner(nk, nk);
    bs = g.tail(nk);
  }
  Hs = 0.5 * (Hs + Hs.transpose());

  PriorFactor prior;
  if (nk == 0) {
    res.ok = true;
    res.message = "no kept blocks";
    return prior;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hs);
  if (es.info() != Eigen::Success) {
    res.message = "eigen-decomposition of the Schur complement failed";
    return {};
  }
  const Eigen::VectorXd l = es.eigenvalues();
  const double lmax = std::max(0.0, l.maxCoeff());
  std::vector<int> keep;
  for (int i = 0; i < nk; ++i)
    if (l(i) > options.eigenvalue_epsilon * lmax) keep.push_back(i);
  Eigen::MatrixXd Jp(keep.size(), nk);
  Eigen::VectorXd r0(keep.size());
  for (std::size_t q = 0; q < keep.size(); ++q) {
    const double s = std::sqrt(l(keep[q]));
    const auto v = es.eigenvectors().col(keep[q]);
    Jp.row(q) = s * v.transpose();
    r0(q) = v.dot(bs) / s;
  }
  MarginalizationAccess::set(&prior, std::move(kept_blocks), std::move(Jp), std::move(r0),
                             nk - static_cast<int>(keep.size()));
  res.ok = true;
  res.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return prior;
}

}  // namespace trail::solver
