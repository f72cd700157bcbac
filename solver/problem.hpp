#pragma once
// Problem description for the trail-odom solver (DESIGN.md section 6).
//
// Parameter blocks are USER-OWNED memory (Ceres-like). Every block has 3 degrees of freedom:
//   * rotation block  Eigen::Matrix3d* R   local update  R <- R Exp(delta)   (so3::boxplus)
//   * vector block    Eigen::Vector3d* v   local update  v <- v + delta
// The solver writes the user's memory in place; it keeps its own backups to undo a rejected
// LM step. Registering the same pointer twice returns the same BlockId.
//
// A residual block reads the CURRENT values of its blocks through pointers it holds itself
// and writes a dim-vector residual and (optionally) the dense ROW-MAJOR Jacobian
//
//            block 0      block 1           block k-1
//          [ d r/d delta0 | d r/d delta1 | ... | d r/d delta_{k-1} ]   dim x (3 k)
//
// w.r.t. the local updates of the blocks, in the order given to add_residual(). The solver
// preallocates both buffers; evaluate() is one virtual call with no heap allocation.
//
// Weights (DESIGN.md section 4): with s = weight * r^T r
//   cost            = 0.5 * scale * rho(s)
//   assembly weight = weight * rho'(s) * scale      (H += J^T W J, g += J^T W r)
// rho(s) = s without a loss. Loss scales c are in sigma units (i.e. on sqrt(s)).
#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <initializer_list>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace trail::solver {

using BlockId = int;
using ResidualId = int;

enum class BlockKind { Rotation, Vector };

/// Abstract residual. Implementations must be safe to evaluate concurrently (they may be
/// evaluated from several TBB threads at once; do not mutate shared state in evaluate()).
class ResidualBlock {
 public:
  virtual ~ResidualBlock() = default;
  /// Residual dimension (constant over the life of the block).
  virtual int dim() const = 0;
  /// residual: dim values. jacobian: nullptr or dim x (3 * num_blocks), row-major.
  /// Return false when the residual cannot be evaluated at the current state (e.g. a time
  /// outside the spline); the solver then skips it and counts it.
  virtual bool evaluate(double* residual, double* jacobian) const = 0;
};

/// Convenience: residual from a callable (one std::function call per evaluation).
class FunctionResidual final : public ResidualBlock {
 public:
  using Fn = std::function<bool(double* residual, double* jacobian)>;
  FunctionResidual(int dim, Fn fn) : dim_(dim), fn_(std::move(fn)) {}
  int dim() const override { return dim_; }
  bool evaluate(double* residual, double* jacobian) const override { return fn_(residual, jacobian); }

 private:
  int dim_;
  Fn fn_;
};

/// Robust loss rho(s) on the weighted squared norm s = weight * r^T r.
struct Loss {
  enum class Type { None, Huber, Cauchy };
  Type type = Type::None;
  double c = 1.0;  ///< threshold in sigma units (|r| / sigma at which the loss bends)

  static Loss none() { return {}; }
  static Loss huber(double c_sigma) { return {Type::Huber, c_sigma}; }
  static Loss cauchy(double c_sigma) { return {Type::Cauchy, c_sigma}; }

  /// rho(s) and rho'(s) (either output may be null).
  ///   Huber:  rho = s (s <= c^2),  2 c sqrt(s) - c^2 otherwise;  rho' = min(1, c / sqrt(s))
  ///   Cauchy: rho = c^2 log(1 + s / c^2);                         rho' = 1 / (1 + s / c^2)
  void evaluate(double s, double* rho, double* drho) const;
};

struct ResidualWeight {
  double weight = 1.0;  ///< nominal weight w_nom = 1 / sigma^2
  double scale = 1.0;   ///< extra multiplier outside the loss (e.g. gamma * alpha_j)
  Loss loss{};

  ResidualWeight() = default;
  ResidualWeight(double w, double sc = 1.0, Loss l = {}) : weight(w), scale(sc), loss(l) {}
};

/// Assembly weight and cost of one residual with squared norm sq = r^T r (section 4).
void apply_weight(const ResidualWeight& w, double sq, double* cost, double* assembly_weight);

/// Deletes a residual: `delete` for one from the heap, the destructor alone for one placed in
/// a ResidualArena (the arena frees the memory). A plain std::unique_ptr converts to it.
struct ResidualDeleter {
  bool in_arena = false;
  ResidualDeleter() = default;
  explicit ResidualDeleter(bool arena) : in_arena(arena) {}
  template <class T, class = std::enable_if_t<std::is_base_of_v<ResidualBlock, T>>>
  ResidualDeleter(const std::default_delete<T>&) {}  // NOLINT: implicit by design
  void operator()(ResidualBlock* r) const {
    if (in_arena)
      r->~ResidualBlock();
    else
      delete r;
  }
};
using ResidualPtr = std::unique_ptr<ResidualBlock, ResidualDeleter>;

/// Memory for a problem's residual objects, in chunks of 64 KiB: one allocation per chunk
/// instead of one per residual (a window adds a few thousand). Objects are destroyed by
/// their ResidualPtr; the memory goes with the arena. Not thread-safe.
class ResidualArena {
 public:
  ResidualArena() = default;
  ~ResidualArena();
  ResidualArena(const ResidualArena&) = delete;
  ResidualArena& operator=(const ResidualArena&) = delete;
  ResidualArena(ResidualArena&& o) noexcept;
  ResidualArena& operator=(ResidualArena&& o) noexcept;
  static constexpr std::size_t kAlign = 64;  ///< chunk alignment: the largest alignof served

  /// A T constructed from args in the arena.
  template <class T, class... Args>
  ResidualPtr make(Args&&... args) {
    static_assert(std::is_base_of_v<ResidualBlock, T>, "T must be a ResidualBlock");
    static_assert(alignof(T) <= kAlign, "over-aligned residual type");
    void* p = allocate(sizeof(T), alignof(T));
    return ResidualPtr(new (p) T(std::forward<Args>(args)...), ResidualDeleter(true));
  }
  /// Whether p lies in this arena's memory.
  bool owns(const void* p) const;
  std::size_t chunks() const { return chunks_.size(); }
  /// Forgets every object made so far and keeps the chunks for the next ones (the objects'
  /// destructors must have run: Problem::clear() destroys its residuals first).
  void rewind() {
    current_ = 0;
    used_ = 0;
  }

 private:
  struct Chunk {
    unsigned char* data;
    std::size_t size;
  };
  void* allocate(std::size_t size, std::size_t align);
  void release();
  std::vector<Chunk> chunks_;
  std::size_t current_ = 0;  // the chunk being filled (chunks after it are free)
  std::size_t used_ = 0;     // bytes used in chunks_[current_]
};

/// A residual's block ids: a view into the problem's flat list (valid while the problem
/// lives and no residual is added).
class BlockSpan {
 public:
  BlockSpan(const BlockId* b, std::size_t n) : b_(b), n_(n) {}
  const BlockId* begin() const { return b_; }
  const BlockId* end() const { return b_ + n_; }
  std::size_t size() const { return n_; }
  BlockId operator[](std::size_t i) const { return b_[i]; }
  bool operator==(const BlockSpan& o) const {
    if (n_ != o.n_) return false;
    for (std::size_t i = 0; i < n_; ++i)
      if (b_[i] != o.b_[i]) return false;
    return true;
  }
  bool operator!=(const BlockSpan& o) const { return !(*this == o); }

 private:
  const BlockId* b_;
  std::size_t n_;
};

class Problem {
 public:
  Problem() = default;
  Problem(const Problem&) = delete;
  Problem& operator=(const Problem&) = delete;
  Problem(Problem&&) = default;
  /// This problem's residuals go before its arena (a member-wise move would free the arena
  /// under them).
  Problem& operator=(Problem&& o) noexcept;

  /// Registers user memory as a block (idempotent per pointer). Memory must outlive the
  /// problem and stay at the same address.
  BlockId add_rotation_block(Eigen::Matrix3d* R);
  BlockId add_vector_block(Eigen::Vector3d* v);
  /// Fixed blocks are constants: never updated, not in the normal equations.
  void set_fixed(BlockId id, bool fixed = true);
  bool is_fixed(BlockId id) const { return blocks_[id].fixed; }

  /// Adds a residual over `blocks` (order = Jacobian column order). Returns its id.
  /// The ids are copied into one flat list (no allocation per residual once it has grown).
  /// A residual from an arena must come from this problem's arena() (std::invalid_argument
  /// otherwise: another problem's arena may be freed first).
  ResidualId add_residual(ResidualPtr residual, const std::vector<BlockId>& blocks, ResidualWeight w = {});
  /// The same over num_blocks ids at `blocks` (e.g. a fixed-size array: no temporary list).
  ResidualId add_residual(ResidualPtr residual, const BlockId* blocks, std::size_t num_blocks,
                          ResidualWeight w = {});
  /// The same for a braced list of ids, {id_a, id_b} (no temporary std::vector).
  ResidualId add_residual(ResidualPtr residual, std::initializer_list<BlockId> blocks, ResidualWeight w = {}) {
    return add_residual(std::move(residual), blocks.begin(), blocks.size(), w);
  }
  /// Where residuals added to this problem can be built without one heap allocation each
  /// (arena().make<T>(...)); it lives as long as the problem.
  ResidualArena& arena() { return arena_; }
  /// Convenience overload for callables.
  ResidualId add_residual(int dim, const std::vector<BlockId>& blocks, FunctionResidual::Fn fn,
                          ResidualWeight w = {});
  /// Re-sets the weight of a residual (e.g. after alpha/gamma are recomputed).
  void set_weight(ResidualId id, const ResidualWeight& w) { residuals_[id].weight = w; }
  const ResidualWeight& weight(ResidualId id) const { return residuals_[id].weight; }

  /// Removes every residual and block and keeps the memory for the next ones: a problem
  /// rebuilt window after window stops allocating once its sizes repeat. Residuals from the
  /// arena made before the call are destroyed (and must not be added afterwards).
  void clear();

  /// BlockId registered for this memory, or -1.
  BlockId find_block(const void* memory) const;

  std::size_t num_blocks() const { return blocks_.size(); }
  std::size_t num_residuals() const { return residuals_.size(); }
  BlockKind block_kind(BlockId id) const { return blocks_[id].kind; }
  double* block_data(BlockId id) const { return blocks_[id].data; }  ///< 9 (rotation) or 3 doubles
  const ResidualBlock& residual(ResidualId id) const { return *residuals_[id].block; }
  BlockSpan residual_blocks(ResidualId id) const {
    return {block_ids_.data() + residuals_[id].first_block, residuals_[id].num_blocks};
  }
  int residual_dim(ResidualId id) const { return residuals_[id].dim; }

  /// Total cost 0.5 * sum scale * rho(s) at the current values (serial; skips failures).
  double evaluate_cost(int* num_failed = nullptr) const;

  /// Applies the local update to one block's user memory (3 values).
  void plus(BlockId id, const double* delta) const;

 private:
  struct Block {
    BlockKind kind;
    double* data;
    bool fixed = false;
  };
  struct Residual {
    ResidualPtr block;
    std::size_t first_block = 0, num_blocks = 0;  // in block_ids_
    ResidualWeight weight;
    int dim = 0;
  };
  BlockId add_block(BlockKind kind, double* data);
  /// Slot of `data` in index_ (an empty slot when absent).
  std::size_t index_slot(const void* data) const;

  std::vector<Block> blocks_;
  ResidualArena arena_;  // before residuals_: destroyed after the residuals it holds
  std::vector<Residual> residuals_;
  std::vector<BlockId> block_ids_;  // every residual's ids, back to back
  // Memory -> BlockId: open addressing with linear probing, load <= 1/2 (a node-based map
  // allocated once per block).
  std::vector<std::pair<const void*, BlockId>> index_;
};

}  // namespace trail::solver
