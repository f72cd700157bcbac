trail_add_test(test_solver
  SOURCES test_linear_solver.cpp test_solver.cpp test_marginalization.cpp test_spline_fit.cpp
  LIBS trail_solver trail_spline TBB::tbb)
# Its own executable: it replaces the global allocator (malloc family, operator new), which
# the sanitizers' own allocator forbids: not built with TRAIL_SANITIZE.
if(NOT TRAIL_SANITIZE)
  trail_add_test(test_solver_alloc
    SOURCES test_solver_alloc.cpp ${PROJECT_SOURCE_DIR}/tests/support/alloc_hooks.cpp
    LIBS trail_solver trail_spline)
endif()
