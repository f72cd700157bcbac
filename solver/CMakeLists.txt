# owned by the solver work; see DESIGN.md section 2 and 6
trail_add_library(trail_solver
  SOURCES problem.cpp linear_solver.cpp program.cpp solver.cpp marginalization.cpp
  DEPS trail_spline Eigen3::Eigen
  PRIVATE_DEPS CHOLMOD::CHOLMOD TBB::tbb)
