trail_add_library(trail_estimator
  SOURCES options.cpp metrics.cpp factors.cpp window_steps.cpp estimator.cpp window.cpp
  DEPS trail_spline trail_solver trail_frontend Eigen3::Eigen)
