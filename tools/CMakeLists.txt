# Sub-command sources; each cmd_<name>.cpp owns one sub-command.
add_executable(trail_odom main.cpp cmd_jacobians.cpp cmd_simulate.cpp cmd_run.cpp
                          cmd_eval.cpp cmd_demo.cpp cmd_bench_suite.cpp bench_suite_report.cpp bench_suite_util.cpp run_support.cpp
                          cmd_convert.cpp)
trail_configure_target(trail_odom)
target_include_directories(trail_odom PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(trail_odom PRIVATE TRAIL_TOOLS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(trail_odom PRIVATE CLI11::CLI11 yaml-cpp)
foreach(lib trail_spline trail_solver trail_sensors trail_frontend trail_estimator)
  if(TARGET ${lib})
    target_link_libraries(trail_odom PRIVATE ${lib})
  endif()
endforeach()
# ROS bag input (run, convert) only when the optional sensors/bag/ target was built.
if(TARGET trail_sensors_bag)
  target_link_libraries(trail_odom PRIVATE trail_sensors_bag)
  target_compile_definitions(trail_odom PRIVATE TRAIL_HAVE_BAG=1)
endif()
install(TARGETS trail_odom RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The embedding example (README "Embedding"); also builds standalone against an install.
add_subdirectory(example)
