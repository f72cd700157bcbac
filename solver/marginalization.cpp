#include "solver/marginalization.hpp"

#include "solver/grow.hpp"
#include "solver/per_dimension.hpp"

#include <optional>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>

#include "spline/so3.hpp"

namespace trail::solver {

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

namespace {
/// The eigen-decomposition of a symmetric matrix (the decompositions read its lower
/// triangle; the scale is its largest entry) with every buffer kept across calls: Eigen 3.4's SelfAdjointEigenSolver::compute allocates the
/// workspace of its Householder reflections on every call. Below kMaxKeptDim dimensions (a
/// window's marginalisation) the same steps as compute() run on kept buffers: scale by the
/// largest entry, tridiagonalise, QR iterations on the tridiagonal matrix, then the
/// reflections applied to its eigenvectors with a kept workspace. From kMaxKeptDim on Eigen
/// applies the reflections blockwise, which allocates more than compute() does, so compute()
/// serves there.
class SymmetricEigen {
 public:
  static constexpr Eigen::Index kMaxKeptDim = 48;  ///< Eigen's Householder BlockSize

  bool compute(const Eigen::Ref<const Eigen::MatrixXd>& A) {
    if (A.rows() >= kMaxKeptDim) {
      es_.compute(A);
      if (es_.info() != Eigen::Success) return false;
      values_ = es_.eigenvalues();
      vectors_ = es_.eigenvectors();
      return true;
    }
    double scale = A.cwiseAbs().maxCoeff();
    if (!(scale > 0.0)) scale = 1.0;
    scaled_ = A / scale;
    tri_.compute(scaled_);
    diag_ = tri_.diagonal();
    subdiag_ = tri_.subDiagonal();
    es_.computeFromTridiagonal(diag_, subdiag_, Eigen::ComputeEigenvectors);
    if (es_.info() != Eigen::Success) return false;
    vectors_ = es_.eigenvectors();
    tri_.matrixQ().applyThisOnTheLeft(vectors_, workspace_);  // vectors_ <- Q vectors_
    values_ = scale * es_.eigenvalues();
    return true;
  }
  const Eigen::VectorXd& eigenvalues() const { return values_; }  ///< ascending
  const Eigen::MatrixXd& eigenvectors() const { return vectors_; }

 private:
  Eigen::MatrixXd scaled_, vectors_;
  Eigen::Tridiagonalization<Eigen::MatrixXd> tri_;
  Eigen::VectorXd diag_, subdiag_, values_;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es_;
  Eigen::Matrix<double, 1, Eigen::Dynamic> workspace_;
};

/// A prior evaluated through a pointer (PriorFactor::add_view_to).
class PriorView final : public ResidualBlock {
 public:
  explicit PriorView(const PriorFactor* prior) : prior_(prior) {}
  int dim() const override { return prior_->dim(); }
  bool evaluate(double* residual, double* jacobian) const override { return prior_->evaluate(residual, jacobian); }

 private:
  const PriorFactor* prior_;
};
}  // namespace

ResidualId PriorFactor::add_prior_residual(Problem& problem, ResidualPtr residual) const {
  // The kept blocks' ids; a sliding window keeps a handful, so they fit on the stack.
  constexpr std::size_t kStack = 32;
  std::array<BlockId, kStack> stack_ids;
  std::vector<BlockId> heap_ids(blocks_.size() > kStack ? blocks_.size() : 0);
  BlockId* ids = blocks_.size() > kStack ? heap_ids.data() : stack_ids.data();
  for (std::size_t i = 0; i < blocks_.size(); ++i) {
    const KeptBlock& b = blocks_[i];
    ids[i] = b.kind == BlockKind::Rotation ? problem.add_rotation_block(reinterpret_cast<Eigen::Matrix3d*>(b.data))
                                           : problem.add_vector_block(reinterpret_cast<Eigen::Vector3d*>(b.data));
  }
  return problem.add_residual(std::move(residual), ids, blocks_.size(), ResidualWeight(1.0));
}

ResidualId PriorFactor::add_to(Problem& problem) const {
  if (empty() || dim() == 0) return -1;
  return add_prior_residual(problem, std::make_unique<PriorFactor>(*this));
}

ResidualId PriorFactor::add_view_to(Problem& problem) const {
  if (empty() || dim() == 0) return -1;
  return add_prior_residual(problem, problem.arena().make<PriorView>(this));
}

void PriorFactor::clear() {
  blocks_.clear();
  J_.resize(0, 0);
  H_.resize(0, 0);
  r0_.resize(0);
  b_.resize(0);
  num_clamped_ = 0;
}

void PriorFactor::rebind(const std::vector<double*>& data) {
  for (std::size_t i = 0; i < blocks_.size() && i < data.size(); ++i) blocks_[i].data = data[i];
}

int PriorFactor::index_of(const void* data) const {
  for (std::size_t i = 0; i < blocks_.size(); ++i)
    if (blocks_[i].data == data) return static_cast<int>(i);
  return -1;
}

// Working memory of Marginalizer::run, kept across calls (sizes repeat window to window).
struct Marginalizer::Impl {
  std::vector<char> removed, kept;
  std::vector<int> used, col, keep;
  std::vector<double> r, J, JtJ_buf, Jtr_buf;
  std::vector<PriorFactor::KeptBlock> kept_blocks;
  // Consecutive one-dimensional residuals on one block list (LiDAR points of one segment):
  // their rows are stacked and summed with one product, then scattered once.
  std::optional<BlockSpan> run_blocks;  // a view into the problem's block list
  int run_cols = 0;
  std::vector<double> run_J, run_WJ, run_r;
  // The matrices sized by the removed and kept dimensions, one set per recent (nm, nk): a
  // sliding window's dimensions alternate, and an Eigen matrix reallocates on every change.
  struct DimBuffers {
    Eigen::MatrixXd H, Hmm_inv, VD, Hkm, HkmHinv, Hs;
    Eigen::VectorXd g, linv, Hinv_gm, bs;
    SymmetricEigen es_removed, es_schur;
  };
  detail::PerDimension<DimBuffers> by_dims;
};

Marginalizer::Marginalizer() : impl_(std::make_unique<Impl>()) {}
Marginalizer::~Marginalizer() = default;
Marginalizer::Marginalizer(Marginalizer&&) noexcept = default;
Marginalizer& Marginalizer::operator=(Marginalizer&&) noexcept = default;

PriorFactor marginalize(const Problem& problem, const std::vector<BlockId>& remove,
                        const MarginalizationOptions& options, MarginalizationResult* result,
                        const Linearization* at_current_state) {
  Marginalizer m;
  PriorFactor prior;
  m.run(problem, remove, options, result, at_current_state, &prior);
  return prior;
}

void Marginalizer::run(const Problem& problem, const std::vector<BlockId>& remove,
                       const MarginalizationOptions& options, MarginalizationResult* result,
                       const Linearization* at_current_state, PriorFactor* prior) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& I = *impl_;
  MarginalizationResult local;
  MarginalizationResult& res = result ? *result : local;
  res = {};
  // The output is written only once the problem has been read in full: the problem may
  // hold this very prior by reference (PriorFactor::add_view_to).
  PriorFactor& out = *prior;
  const int nb = static_cast<int>(problem.num_blocks());
  const int nr = static_cast<int>(problem.num_residuals());

  detail::assign_grown(I.removed, nb, 0);
  for (BlockId b : remove)
    if (b >= 0 && b < nb && !problem.is_fixed(b)) I.removed[b] = 1;

  I.used.clear();
  for (int i = 0; i < nr; ++i) {
    bool touches = false;
    for (BlockId b : problem.residual_blocks(i)) touches |= I.removed[b] != 0;
    if (options.use_all_residuals || touches) I.used.push_back(i);
  }
  // Column index: removed blocks first, then kept (each in BlockId order).
  detail::assign_grown(I.col, nb, -1);
  detail::assign_grown(I.kept, nb, 0);
  for (int i : I.used)
    for (BlockId b : problem.residual_blocks(i))
      if (!problem.is_fixed(b) && !I.removed[b]) I.kept[b] = 1;
  int m = 0, k = 0;
  for (int b = 0; b < nb; ++b)
    if (I.removed[b]) I.col[b] = 3 * m++;
  // The kept blocks and their linearisation points (copied into the prior at the end).
  std::vector<PriorFactor::KeptBlock>& kept_blocks = I.kept_blocks;
  kept_blocks.clear();
  for (int b = 0; b < nb; ++b) {
    if (!I.kept[b]) continue;
    I.col[b] = 3 * (m + k++);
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

  // (nm, nk) as one key; windows are far below 32768 removed dimensions.
  Impl::DimBuffers& B = I.by_dims.get(nm < 32768 && nk < 65536 ? nm * 65536 + nk : -1);
  Eigen::MatrixXd& H = B.H;
  Eigen::VectorXd& g = B.g;
  H.setZero(n, n);
  g.setZero(n);
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using MatMap = Eigen::Map<Eigen::MatrixXd>;
  using VecMap = Eigen::Map<Eigen::VectorXd>;
  // A cols x cols product and a cols vector in buffers that only grow (their sizes alternate
  // between residual kinds).
  auto JtJ_for = [&](int cols) {
    if (I.JtJ_buf.size() < std::size_t(cols) * std::size_t(cols)) I.JtJ_buf.resize(std::size_t(cols) * std::size_t(cols));
    if (I.Jtr_buf.size() < std::size_t(cols)) I.Jtr_buf.resize(std::size_t(cols));
    return std::make_pair(MatMap(I.JtJ_buf.data(), cols, cols), VecMap(I.Jtr_buf.data(), cols));
  };
  // H(col a, col b) += M(3a.., 3b..) and g(col a) += v(3a..) for one residual's blocks.
  auto scatter = [&](const BlockSpan& blocks, const MatMap& M, const VecMap& v) {
    for (std::size_t a = 0; a < blocks.size(); ++a) {
      const int ca = I.col[blocks[a]];
      if (ca < 0) continue;
      g.segment<3>(ca) += v.segment<3>(3 * a);
      for (std::size_t b = 0; b < blocks.size(); ++b) {
        const int cb = I.col[blocks[b]];
        if (cb < 0) continue;
        H.block<3, 3>(ca, cb) += M.block<3, 3>(3 * a, 3 * b);
      }
    }
  };
  auto flush_run = [&]() {
    if (!I.run_blocks || I.run_r.empty()) return;
    const int rows = static_cast<int>(I.run_r.size());
    const Eigen::Map<const RowMat> Jr(I.run_J.data(), rows, I.run_cols);
    const Eigen::Map<const RowMat> WJr(I.run_WJ.data(), rows, I.run_cols);
    const Eigen::Map<const Eigen::VectorXd> rr(I.run_r.data(), rows);
    auto [JtJ, Jtr] = JtJ_for(I.run_cols);
    JtJ.noalias() = Jr.transpose() * WJr;
    Jtr.noalias() = WJr.transpose() * rr;
    scatter(*I.run_blocks, JtJ, Jtr);
    I.run_blocks.reset();
    I.run_J.clear();
    I.run_WJ.clear();
    I.run_r.clear();
  };
  I.run_blocks.reset();
  I.run_J.clear();
  I.run_WJ.clear();
  I.run_r.clear();
  const Linearization* lin =
      at_current_state && at_current_state->problem == &problem ? at_current_state : nullptr;
  for (int i : I.used) {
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
      detail::assign_grown(I.r, dim, 0.0);
      detail::assign_grown(I.J, static_cast<std::size_t>(dim) * cols, 0.0);
      if (!problem.residual(i).evaluate(I.r.data(), I.J.data())) {
        ++res.num_failed;
        continue;
      }
      const double sq = Eigen::Map<const Eigen::VectorXd>(I.r.data(), dim).squaredNorm();
      if (!std::isfinite(sq)) {
        ++res.num_failed;
        continue;
      }
      double cost;
      apply_weight(problem.weight(i), sq, &cost, &W);
      rp = I.r.data();
      Jp = I.J.data();
    }
    const Eigen::Map<const Eigen::VectorXd> rv(rp, dim);
    ++res.num_residuals_used;
    if (dim == 1) {  // join the run of one-dimensional residuals on this block list
      if (!I.run_blocks || *I.run_blocks != blocks) {
        flush_run();
        I.run_blocks = blocks;
        I.run_cols = cols;
      }
      I.run_J.insert(I.run_J.end(), Jp, Jp + cols);
      for (int c = 0; c < cols; ++c) I.run_WJ.push_back(W * Jp[c]);
      I.run_r.push_back(rp[0]);
      continue;
    }
    const Eigen::Map<const RowMat> Jm(Jp, dim, cols);
    auto [JtJ, Jtr] = JtJ_for(cols);
    JtJ.noalias() = W * Jm.transpose() * Jm;
    Jtr.noalias() = W * Jm.transpose() * rv;
    scatter(blocks, JtJ, Jtr);
  }
  flush_run();

  auto fail = [&](const char* why) {
    res.message = why;
    out.clear();
  };
  // Schur complement with a pseudo-inverse of H_mm (guards a rank-deficient removed part):
  // H* = H_kk - H_km H_mm^+ H_mk, b* = g_k - H_km H_mm^+ g_m, each product into kept memory.
  Eigen::MatrixXd& Hs = B.Hs;
  Eigen::VectorXd& bs = B.bs;
  Hs = H.bottomRightCorner(nk, nk);
  bs = g.tail(nk);
  if (nm > 0) {
    if (!B.es_removed.compute(H.topLeftCorner(nm, nm))) return fail("eigen-decomposition of the removed block failed");
    const Eigen::VectorXd& l = B.es_removed.eigenvalues();
    const Eigen::MatrixXd& V = B.es_removed.eigenvectors();
    const double lmax = std::max(0.0, l.maxCoeff());
    B.linv.resize(nm);
    for (int i = 0; i < nm; ++i) B.linv(i) = l(i) > options.eigenvalue_epsilon * lmax ? 1.0 / l(i) : 0.0;
    B.VD.noalias() = V * B.linv.asDiagonal();
    B.Hmm_inv.noalias() = B.VD * V.transpose();
    B.Hkm = H.bottomLeftCorner(nk, nm);
    B.HkmHinv.noalias() = B.Hkm * B.Hmm_inv;
    Hs.noalias() -= B.HkmHinv * B.Hkm.transpose();
    B.Hinv_gm.noalias() = B.Hmm_inv * g.head(nm);
    bs.noalias() -= B.Hkm * B.Hinv_gm;
  }
  // Symmetrise: the eigen-solver reads the lower triangle, 0.5 (H*_ij + H*_ji) there.
  for (int j = 0; j < nk; ++j)
    for (int i = j + 1; i < nk; ++i) Hs(i, j) = Hs(j, i) = 0.5 * (Hs(i, j) + Hs(j, i));

  if (nk == 0) {
    out.clear();
    res.ok = true;
    res.message = "no kept blocks";
    return;
  }
  if (!B.es_schur.compute(Hs)) return fail("eigen-decomposition of the Schur complement failed");
  const Eigen::VectorXd& l = B.es_schur.eigenvalues();
  const Eigen::MatrixXd& V = B.es_schur.eigenvectors();
  const double lmax = std::max(0.0, l.maxCoeff());
  I.keep.clear();
  for (int i = 0; i < nk; ++i)
    if (l(i) > options.eigenvalue_epsilon * lmax) I.keep.push_back(i);
  const int nq = static_cast<int>(I.keep.size());
  // J = sqrt(L) V^T, r0 = sqrt(L)^-1 V^T b*, so that J^T J = H* and J^T r0 = b*. The
  // problem is no longer read: the prior may be written (its storage is kept where the sizes
  // repeat).
  out.blocks_.assign(kept_blocks.begin(), kept_blocks.end());
  out.J_.resize(nq, nk);
  out.r0_.resize(nq);
  for (int q = 0; q < nq; ++q) {
    const double s = std::sqrt(l(I.keep[std::size_t(q)]));
    const auto v = V.col(I.keep[std::size_t(q)]);
    out.J_.row(q) = s * v.transpose();
    out.r0_(q) = v.dot(bs) / s;
  }
  out.H_.noalias() = out.J_.transpose() * out.J_;
  out.b_.noalias() = out.J_.transpose() * out.r0_;
  out.num_clamped_ = nk - nq;
  res.ok = true;
  res.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace trail::solver
