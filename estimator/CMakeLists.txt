trail_add_library(trail_estimator
  SOURCES options.cpp metrics.cpp factors.cpp window_steps.cpp estimator.cpp window.cpp radar_step.cpp recovery.cpp joint_solve.cpp lidar_step.cpp pipeline.cpp
  DEPS trail_spline trail_solver trail_frontend trail_sensors Eigen3::Eigen
  PRIVATE_DEPS TBB::tbb)
