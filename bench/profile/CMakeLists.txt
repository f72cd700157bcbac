# trail_bench_profile: scaling, memory, allocations and latency of the estimator (the profile
# half of the evaluation suite; its output is included by `trail_odom bench-suite`).
add_executable(trail_bench_profile bench_profile.cpp profile_runs.cpp alloc_counter.cpp
               ${PROJECT_SOURCE_DIR}/tools/bench_suite_util.cpp
               ${PROJECT_SOURCE_DIR}/tests/support/alloc_hooks.cpp)
target_include_directories(trail_bench_profile PRIVATE ${PROJECT_SOURCE_DIR}/tests)
trail_configure_target(trail_bench_profile)
target_link_libraries(trail_bench_profile PRIVATE trail_estimator trail_frontend trail_sensors
                      CLI11::CLI11 ${CMAKE_DL_LIBS})
# Symbols in the dynamic table, so that the allocation counter can find Solver::solve.
set_target_properties(trail_bench_profile PROPERTIES ENABLE_EXPORTS ON)
target_compile_definitions(trail_bench_profile PRIVATE TRAIL_PROFILE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
