trail_add_library(trail_spline
  SOURCES so3.cpp spline.cpp residuals.cpp jacobian_check.cpp
  DEPS Eigen3::Eigen)
