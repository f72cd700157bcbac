# trail_bench_solver: window solve vs Ceres, dense vs CHOLMOD, long batches (bench/README.md).
add_executable(trail_bench_solver bench_solver.cpp window_scenario.cpp ceres_window.cpp)
trail_configure_target(trail_bench_solver)
target_link_libraries(trail_bench_solver PRIVATE trail_solver trail_spline)
find_package(Ceres QUIET)
if(Ceres_FOUND)
  target_link_libraries(trail_bench_solver PRIVATE Ceres::ceres)
  target_compile_definitions(trail_bench_solver PRIVATE TRAIL_HAVE_CERES=1)
  # Ceres' headers trip some of our warnings; they are not our code.
  target_compile_options(trail_bench_solver PRIVATE -Wno-unused-parameter)
else()
  message(STATUS "trail_bench_solver: Ceres not found, the Ceres comparison is skipped")
endif()
