#include "solver/linear_solver.hpp"

#include "solver/grow.hpp"
#include "solver/per_dimension.hpp"

#include <cholmod.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>

namespace trail::solver {

int BlockSparseSymmetric::find(int i, int j) const {
  if (i > j) std::swap(i, j);
  const auto first = row_block.begin() + col_start[j];
  const auto last = row_block.begin() + col_start[j + 1];
  const auto it = std::lower_bound(first, last, i);
  return (it != last && *it == i) ? static_cast<int>(it - row_block.begin()) : -1;
}

void BlockSparseSymmetric::set_pattern(int n, std::vector<std::pair<int, int>> pairs) {
  set_pattern(n, &pairs);
}

void BlockSparseSymmetric::set_pattern(int n, std::vector<std::pair<int, int>>* pairs_scratch) {
  std::vector<std::pair<int, int>>& pairs = *pairs_scratch;
  num_blocks = n;
  for (auto& p : pairs)
    if (p.first > p.second) std::swap(p.first, p.second);
  for (int j = 0; j < n; ++j) pairs.emplace_back(j, j);
  // Sort by column, then row: the diagonal ends up last in its column.
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) {
    return a.second != b.second ? a.second < b.second : a.first < b.first;
  });
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  detail::assign_grown(col_start, n + 1, 0);
  row_block.resize(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    row_block[k] = pairs[k].first;
    ++col_start[pairs[k].second + 1];
  }
  for (int j = 0; j < n; ++j) col_start[j + 1] += col_start[j];
  detail::assign_grown(values, 9 * pairs.size(), 0.0);
}

Eigen::MatrixXd BlockSparseSymmetric::to_dense() const {
  Eigen::MatrixXd A;
  to_dense(&A);
  return A;
}

void BlockSparseSymmetric::to_dense(Eigen::MatrixXd* out) const {
  Eigen::MatrixXd& A = *out;
  A.setZero(dim(), dim());
  for (int j = 0; j < num_blocks; ++j) {
    for (int k = col_start[j]; k < col_start[j + 1]; ++k) {
      const int i = row_block[k];
      const Eigen::Map<const Eigen::Matrix3d> B(&values[9 * k]);
      if (i == j) {
        // Diagonal block: trust the upper triangle only.
        Eigen::Matrix3d S = B.triangularView<Eigen::Upper>();
        S.triangularView<Eigen::StrictlyLower>() = B.transpose().triangularView<Eigen::StrictlyLower>();
        A.block<3, 3>(3 * j, 3 * j) = S;
      } else {
        A.block<3, 3>(3 * i, 3 * j) = B;
        A.block<3, 3>(3 * j, 3 * i) = B.transpose();
      }
    }
  }
}

Eigen::VectorXd BlockSparseSymmetric::multiply(const Eigen::VectorXd& x) const {
  return to_dense() * x;
}

namespace {

class DenseLdlt final : public LinearSolver {
 public:
  bool factorize(const BlockSparseSymmetric& H, std::string* message) override {
    // One dense matrix and factorisation per recent dimension: no reallocation when a
    // window's size alternates (per_dimension.hpp).
    cur_ = &per_dim_.get(H.dim());
    Eigen::MatrixXd& A_ = cur_->A;
    Eigen::LDLT<Eigen::MatrixXd>& ldlt_ = cur_->ldlt;
    H.to_dense(&A_);
    ldlt_.compute(A_);
    if (ldlt_.info() != Eigen::Success) {
      if (message) *message = "dense LDLT: numerical issue";
      ok_ = false;
      return false;
    }
    const auto D = ldlt_.vectorD();  // a view: no copy
    const double dmax = D.size() ? D.cwiseAbs().maxCoeff() : 0.0;
    // Window problems span a wide range of information (bias random walk ~1e10 next to
    // weakly observed directions ~1e-2), so the pivot test is far below eps * dmax: it only
    // rejects pivots that are zero or negative up to rounding.
    const double eps = std::numeric_limits<double>::epsilon();
    const double tiny = eps * std::sqrt(eps) * dmax;
    for (Eigen::Index i = 0; i < D.size(); ++i) {
      if (!(D(i) > tiny)) {
        if (message)
          *message = "dense LDLT: matrix is not positive definite (pivot " + std::to_string(D(i)) + ")";
        ok_ = false;
        return false;
      }
    }
    ok_ = true;
    return true;
  }
  bool solve(const Eigen::VectorXd& rhs, Eigen::VectorXd* x, std::string* message) override {
    if (!ok_) {
      if (message) *message = "dense LDLT: no valid factorisation";
      return false;
    }
    *x = cur_->ldlt.solve(rhs);
    return true;
  }

 private:
  struct Factor {
    Eigen::MatrixXd A;
    Eigen::LDLT<Eigen::MatrixXd> ldlt;
  };
  detail::PerDimension<Factor> per_dim_;
  Factor* cur_ = nullptr;
  bool ok_ = false;
};

class Cholmod final : public LinearSolver {
 public:
  Cholmod() {
    cholmod_start(&c_);
    c_.print = 0;
    c_.error_handler = nullptr;
    c_.final_ll = 1;  // simplicial LL^T: an indefinite matrix fails (LDL^T would accept it)
    c_.final_asis = 1;  // factorize() relies on it: L is left as the numeric step makes it
  }
  ~Cholmod() override {
    release();
    cholmod_finish(&c_);
  }
  Cholmod(const Cholmod&) = delete;
  Cholmod& operator=(const Cholmod&) = delete;

  int num_symbolic_analyses() const override { return analyses_; }

  bool factorize(const BlockSparseSymmetric& H, std::string* message) override {
    ok_ = false;
    if (!L_ || !(H.num_blocks == nb_ && H.col_start == col_start_ && H.row_block == row_block_)) {
      if (!analyse(H, message)) return false;
    }
    double* x = static_cast<double*>(S_->x);
    for (std::size_t k = 0; k < src_.size(); ++k) x[k] = H.values[src_[k]];
    // What cholmod_factorize does (CHOLMOD 3, final_asis), minus the two permuted copies
    // of A it allocates per call: S_ already is that copy.
    c_.status = CHOLMOD_OK;
    const std::size_t n = L_->n, nsuper = L_->is_super ? L_->nsuper : 0;
    cholmod_allocate_work(n, 2 * nsuper + 2 * n, 0, &c_);  // a no-op once allocated
    double beta[2] = {0.0, 0.0};
    if (c_.status == CHOLMOD_OK) {
      if (L_->is_super) {
        cholmod_super_numeric(S_, nullptr, beta, L_, &c_);
      } else {
        const std::size_t grow2 = c_.grow2;
        L_->is_ll = c_.final_ll ? 1 : 0;
        if (L_->xtype == CHOLMOD_PATTERN && c_.final_pack) c_.grow2 = 0;
        cholmod_rowfac(S_, nullptr, beta, 0, n, L_, &c_);
        c_.grow2 = grow2;
      }
    }
    const int status = c_.status >= CHOLMOD_OK;
    if (!status || c_.status == CHOLMOD_OUT_OF_MEMORY) {
      if (message) *message = "CHOLMOD: factorisation failed (status " + std::to_string(c_.status) + ")";
      return false;
    }
    if (c_.status == CHOLMOD_NOT_POSDEF || L_->minor < L_->n) {
      if (message)
        *message = "CHOLMOD: matrix is not positive definite (leading minor " +
                   std::to_string(L_->minor) + " of " + std::to_string(L_->n) + ")";
      return false;
    }
    ok_ = true;
    return true;
  }

  bool solve(const Eigen::VectorXd& rhs, Eigen::VectorXd* out, std::string* message) override {
    if (!ok_) {
      if (message) *message = "CHOLMOD: no valid factorisation";
      return false;
    }
    cholmod_dense B;
    B.nrow = B.d = static_cast<size_t>(rhs.size());
    B.ncol = 1;
    B.nzmax = B.nrow;
    B.x = const_cast<double*>(rhs.data());
    B.z = nullptr;
    B.xtype = CHOLMOD_REAL;
    B.dtype = CHOLMOD_DOUBLE;
    // cholmod_solve2 (what cholmod_solve calls) keeps the result and its workspaces X_, Y_,
    // E_ for the next solve of the same size: no allocation in steady state.
    // Its simplicial path asks for a 4 x n workspace Y but leaves Y shaped 1 x n (CHOLMOD 3),
    // so the next call would reallocate it: give Y back the shape it asks for (always a valid
    // description of Y's storage, nzmax >= 4 n).
    const std::size_t n = L_->n;
    if (Y_ && !L_->is_super && Y_->xtype == CHOLMOD_REAL && Y_->nzmax >= 4 * n) {
      Y_->nrow = Y_->d = 4;
      Y_->ncol = n;
    }
    if (!cholmod_solve2(CHOLMOD_A, L_, &B, nullptr, &X_, nullptr, &Y_, &E_, &c_) || !X_) {
      if (message) *message = "CHOLMOD: solve failed (status " + std::to_string(c_.status) + ")";
      return false;
    }
    *out = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(X_->x), rhs.size());
    return true;
  }

 private:
  void release() {
    if (L_) cholmod_free_factor(&L_, &c_);
    if (A_) cholmod_free_sparse(&A_, &c_);
    if (S_) cholmod_free_sparse(&S_, &c_);
    if (X_) cholmod_free_dense(&X_, &c_);
    if (Y_) cholmod_free_dense(&Y_, &c_);
    if (E_) cholmod_free_dense(&E_, &c_);
  }

  bool analyse(const BlockSparseSymmetric& H, std::string* message) {
    release();
    nb_ = H.num_blocks;
    col_start_ = H.col_start;
    row_block_ = H.row_block;
    const int n = H.dim();
    // Scalar upper-triangular CSC pattern and the map from its entries to H.values.
    src_.clear();
    std::vector<int> p(n + 1, 0), rows;
    for (int j = 0; j < nb_; ++j) {
      for (int cc = 0; cc < 3; ++cc) {
        for (int k = H.col_start[j]; k < H.col_start[j + 1]; ++k) {
          const int i = H.row_block[k];
          const int rmax = (i == j) ? cc : 2;
          for (int rr = 0; rr <= rmax; ++rr) {
            rows.push_back(3 * i + rr);
            src_.push_back(9 * k + 3 * cc + rr);
          }
        }
        p[3 * j + cc + 1] = static_cast<int>(rows.size());
      }
    }
    A_ = cholmod_allocate_sparse(n, n, rows.size(), /*sorted=*/1, /*packed=*/1, /*stype=*/1,
                                 CHOLMOD_REAL, &c_);
    if (!A_) {
      if (message) *message = "CHOLMOD: out of memory allocating the matrix";
      nb_ = -1;
      return false;
    }
    std::copy(p.begin(), p.end(), static_cast<int*>(A_->p));
    std::copy(rows.begin(), rows.end(), static_cast<int*>(A_->i));
    L_ = cholmod_analyze(A_, &c_);
    if (!L_) {
      if (message) *message = "CHOLMOD: symbolic analysis failed (status " + std::to_string(c_.status) + ")";
      nb_ = -1;
      return false;
    }
    cholmod_free_sparse(&A_, &c_);  // the pattern only served the analysis
    if (!permute(n, p, rows)) {
      if (message) *message = "CHOLMOD: out of memory allocating the permuted matrix";
      nb_ = -1;
      return false;
    }
    ++analyses_;
    return true;
  }

  // S_ = the fill-reducing permutation of H as the numeric factorisation wants it: C = P H P^T
  // upper (simplicial, stype 1) or lower (supernodal, stype -1), columns sorted, exactly
  // what cholmod_factorize builds with two cholmod_ptranspose calls; src_ is remapped onto
  // S_'s entries. On entry p, rows, src_ describe the upper triangle of H.
  bool permute(int n, const std::vector<int>& p, const std::vector<int>& rows) {
    const int* perm = static_cast<const int*>(L_->Perm);
    std::vector<int> inv(n);
    for (int k = 0; k < n; ++k) inv[perm ? perm[k] : k] = k;
    const bool lower = L_->is_super;
    const std::size_t nnz = rows.size();
    std::vector<int> col_of(nnz), row_of(nnz), start(n + 1, 0);
    for (int c = 0; c < n; ++c)
      for (int k = p[c]; k < p[c + 1]; ++k) {
        const int a = inv[rows[k]], b = inv[c];
        col_of[k] = lower ? std::min(a, b) : std::max(a, b);
        row_of[k] = lower ? std::max(a, b) : std::min(a, b);
        ++start[col_of[k] + 1];
      }
    for (int c = 0; c < n; ++c) start[c + 1] += start[c];
    std::vector<std::pair<int, int>> entries(nnz);  // (row, src), bucketed by column
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < nnz; ++k) entries[fill[col_of[k]]++] = {row_of[k], src_[k]};
    for (int c = 0; c < n; ++c) std::sort(entries.begin() + start[c], entries.begin() + start[c + 1]);
    S_ = cholmod_allocate_sparse(n, n, nnz, /*sorted=*/1, /*packed=*/1, /*stype=*/lower ? -1 : 1, CHOLMOD_REAL,
                                 &c_);
    if (!S_) return false;
    std::copy(start.begin(), start.end(), static_cast<int*>(S_->p));
    int* si = static_cast<int*>(S_->i);
    for (std::size_t k = 0; k < nnz; ++k) {
      si[k] = entries[k].first;
      src_[k] = entries[k].second;
    }
    return true;
  }

  cholmod_common c_;
  cholmod_sparse* A_ = nullptr;  // H's pattern for the analysis (freed after it)
  cholmod_sparse* S_ = nullptr;  // P H P^T, the matrix factorised (see permute)
  cholmod_factor* L_ = nullptr;
  cholmod_dense *X_ = nullptr, *Y_ = nullptr, *E_ = nullptr;  // solve result and workspaces
  int nb_ = -1;
  std::vector<int> col_start_, row_block_, src_;
  int analyses_ = 0;
  bool ok_ = false;
};

}  // namespace

std::unique_ptr<LinearSolver> LinearSolver::create(LinearSolverType type) {
  if (type == LinearSolverType::Cholmod) return std::make_unique<Cholmod>();
  return std::make_unique<DenseLdlt>();
}

}  // namespace trail::solver
