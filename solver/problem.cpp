#include "solver/problem.hpp"

#include <algorithm>
#include <cstdint>

#include <cassert>
#include <cmath>
#include <new>
#include <stdexcept>
#include <utility>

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

std::size_t Problem::index_slot(const void* data) const {
  // Fibonacci hashing of the address (its low bits are alignment).
  const auto h = static_cast<std::size_t>(reinterpret_cast<std::uintptr_t>(data) * 0x9e3779b97f4a7c15ULL);
  const std::size_t mask = index_.size() - 1;
  for (std::size_t i = (h >> 16) & mask;; i = (i + 1) & mask)
    if (index_[i].first == data || index_[i].first == nullptr) return i;
}

BlockId Problem::add_block(BlockKind kind, double* data) {
  assert(data != nullptr);
  if (2 * (blocks_.size() + 1) > index_.size()) {
    // Grow (and rehash) before the insert: load stays <= 1/2.
    std::size_t cap = 64;  // a power of two: index_slot masks
    while (cap < 4 * (blocks_.size() + 1)) cap *= 2;
    std::vector<std::pair<const void*, BlockId>> old(cap);
    old.swap(index_);
    for (const auto& e : old)
      if (e.first) index_[index_slot(e.first)] = e;
  }
  auto& slot = index_[index_slot(data)];
  if (slot.first) {
    assert(blocks_[slot.second].kind == kind && "memory registered with another block kind");
    return slot.second;
  }
  const BlockId id = static_cast<BlockId>(blocks_.size());
  blocks_.push_back({kind, data, false});
  slot = {data, id};
  return id;
}

BlockId Problem::add_rotation_block(Eigen::Matrix3d* R) { return add_block(BlockKind::Rotation, R->data()); }
BlockId Problem::add_vector_block(Eigen::Vector3d* v) { return add_block(BlockKind::Vector, v->data()); }

void Problem::set_fixed(BlockId id, bool fixed) { blocks_[id].fixed = fixed; }

BlockId Problem::find_block(const void* memory) const {
  if (index_.empty() || memory == nullptr) return -1;
  const auto& e = index_[index_slot(memory)];
  return e.first ? e.second : -1;
}

namespace {
constexpr std::size_t kArenaAlign = ResidualArena::kAlign;
constexpr std::size_t kArenaChunk = 64 * 1024;  // bytes per chunk (a large object gets its own)
}  // namespace

ResidualArena::~ResidualArena() { release(); }

ResidualArena::ResidualArena(ResidualArena&& o) noexcept { *this = std::move(o); }

ResidualArena& ResidualArena::operator=(ResidualArena&& o) noexcept {
  if (this != &o) {
    release();
    chunks_ = std::exchange(o.chunks_, {});
    current_ = std::exchange(o.current_, 0);
    used_ = std::exchange(o.used_, 0);
  }
  return *this;
}

void ResidualArena::release() {
  for (const Chunk& c : chunks_) ::operator delete(c.data, std::align_val_t{kArenaAlign});
  chunks_.clear();
  current_ = 0;
  used_ = 0;
}

void* ResidualArena::allocate(std::size_t size, std::size_t align) {
  assert(align <= kArenaAlign && (align & (align - 1)) == 0);
  std::size_t at = (used_ + align - 1) & ~(align - 1);
  if (chunks_.empty() || at + size > chunks_[current_].size) {
    // The next chunk kept by rewind() when it is big enough (a large object skips the ones
    // too small for it: they stay free until the next rewind), else a new one at the end.
    std::size_t next = chunks_.empty() ? 0 : current_ + 1;
    while (next < chunks_.size() && chunks_[next].size < size) ++next;
    if (next == chunks_.size()) {
      const std::size_t bytes = std::max(kArenaChunk, size);
      // Room first, so that the push below cannot throw and leak the chunk (geometric
      // growth: reserve(size + 1) would reallocate the list for every chunk).
      if (chunks_.size() == chunks_.capacity()) chunks_.reserve(std::max<std::size_t>(8, 2 * chunks_.size()));
      auto* data = static_cast<unsigned char*>(::operator new(bytes, std::align_val_t{kArenaAlign}));
      chunks_.push_back({data, bytes});
    }
    current_ = next;
    at = 0;
  }
  used_ = at + size;
  return chunks_[current_].data + at;
}

bool ResidualArena::owns(const void* p) const {
  const auto* b = static_cast<const unsigned char*>(p);
  // The chunk being filled first: a residual is added right after it is made (one
  // comparison).
  if (!chunks_.empty()) {
    const Chunk& c = chunks_[current_];
    if (b >= c.data && b < c.data + c.size) return true;
  }
  for (const Chunk& c : chunks_)
    if (b >= c.data && b < c.data + c.size) return true;
  return false;
}

Problem& Problem::operator=(Problem&& o) noexcept {
  if (this != &o) {
    residuals_.clear();  // destroyed while their arena still holds them
    blocks_ = std::move(o.blocks_);
    arena_ = std::move(o.arena_);
    residuals_ = std::move(o.residuals_);
    block_ids_ = std::move(o.block_ids_);
    index_ = std::move(o.index_);
  }
  return *this;
}

ResidualId Problem::add_residual(ResidualPtr residual, const std::vector<BlockId>& blocks, ResidualWeight w) {
  return add_residual(std::move(residual), blocks.data(), blocks.size(), w);
}

ResidualId Problem::add_residual(ResidualPtr residual, const BlockId* blocks, std::size_t num_blocks,
                                 ResidualWeight w) {
  assert(residual && num_blocks > 0);
  if (residual.get_deleter().in_arena && !arena_.owns(residual.get()))
    throw std::invalid_argument("Problem::add_residual: a residual from another problem's arena");
  for (std::size_t i = 0; i < num_blocks; ++i) assert(blocks[i] >= 0 && blocks[i] < static_cast<BlockId>(blocks_.size()));
  const int dim = residual->dim();
  const std::size_t first = block_ids_.size();
  block_ids_.insert(block_ids_.end(), blocks, blocks + num_blocks);
  residuals_.push_back({std::move(residual), first, num_blocks, w, dim});
  return static_cast<ResidualId>(residuals_.size() - 1);
}

void Problem::clear() {
  residuals_.clear();  // destroyed while their arena still holds them
  arena_.rewind();
  blocks_.clear();
  block_ids_.clear();
  std::fill(index_.begin(), index_.end(), std::pair<const void*, BlockId>{nullptr, 0});
}

ResidualId Problem::add_residual(int dim, const std::vector<BlockId>& blocks, FunctionResidual::Fn fn,
                                 ResidualWeight w) {
  return add_residual(std::make_unique<FunctionResidual>(dim, std::move(fn)), blocks, w);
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
