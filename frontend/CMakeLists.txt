# trail_frontend: LiDAR preprocessing, scan normals and degeneracy diagnosis, radar
# filtering and ego-velocity, alpha/gamma weighting, local map and plane association.
# Only sensors/types.hpp (header-only) is used from sensors/; nanoflann stays private.
find_package(Threads REQUIRED)
trail_add_library(trail_frontend
  SOURCES
    preprocess.cpp
    kdtree.cpp
    normals.cpp
    sym3.cpp
    weighting.cpp
    radar_filter.cpp
    local_map.cpp
  DEPS Eigen3::Eigen
  PRIVATE_DEPS nanoflann::nanoflann TBB::tbb Threads::Threads)
