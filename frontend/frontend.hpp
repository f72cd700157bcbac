#pragma once
// Umbrella header of trail_frontend. Per window the estimator calls, in order:
//   filterByVelocity / ransacEgoVelocity  (radar inliers, step 2)
//   preprocess -> estimateScanNormals -> diagnoseDegeneracy  (step 4)
//   computeRadarWeights -> RadarWeights::scale(mode, j)      (steps 5-6)
//   LocalMap::associate (batch, up to 3 rounds)              (step 7)
//   LocalMap::insert with the deskewed world scan            (step 9)
#include "frontend/kdtree.hpp"
#include "frontend/local_map.hpp"
#include "frontend/normals.hpp"
#include "frontend/preprocess.hpp"
#include "frontend/radar_filter.hpp"
#include "frontend/weighting.hpp"
