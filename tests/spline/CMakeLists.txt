trail_add_test(test_spline
  SOURCES test_so3.cpp test_spline.cpp test_residuals.cpp
  LIBS trail_spline)
