trail_add_test(test_solver
  SOURCES test_linear_solver.cpp test_solver.cpp test_marginalization.cpp test_spline_fit.cpp
  LIBS trail_solver trail_spline)
