#include "frontend/kdtree.hpp"

#include <nanoflann.hpp>

namespace trail::frontend {

namespace {
struct Cloud {
  std::vector<Eigen::Vector3f> pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return pts[i][static_cast<int>(dim)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Cloud>, Cloud, 3,
                                                  std::size_t>;
}  // namespace

struct KdTree3f::Impl {
  Cloud cloud;
  Index index;
  explicit Impl(std::vector<Eigen::Vector3f> p)
      : cloud{std::move(p)}, index(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(24)) {
    index.buildIndex();
  }
};

KdTree3f::KdTree3f(std::vector<Eigen::Vector3f> points) : impl_(std::make_unique<Impl>(std::move(points))) {}
KdTree3f::~KdTree3f() = default;
KdTree3f::KdTree3f(KdTree3f&&) noexcept = default;
KdTree3f& KdTree3f::operator=(KdTree3f&&) noexcept = default;

std::size_t KdTree3f::size() const { return impl_->cloud.pts.size(); }
const std::vector<Eigen::Vector3f>& KdTree3f::points() const { return impl_->cloud.pts; }

std::size_t KdTree3f::knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::size_t>* indices,
                          std::vector<float>* sq_dists) const {
  const std::size_t kk = std::min(k, size());
  indices->resize(kk);
  sq_dists->resize(kk);
  if (kk == 0) return 0;
  const std::size_t found = impl_->index.knnSearch(query.data(), kk, indices->data(), sq_dists->data());
  indices->resize(found);
  sq_dists->resize(found);
  return found;
}

}  // namespace trail::frontend
