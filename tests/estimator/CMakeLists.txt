trail_add_test(test_estimator
  SOURCES test_metrics.cpp test_estimator_input.cpp test_input_checks.cpp test_factors.cpp test_odometry.cpp
          test_faults.cpp test_fault_matrix.cpp test_determinism.cpp test_window_steps.cpp
          test_doppler_sign.cpp test_model_exact.cpp test_gamma_ceiling.cpp
  LIBS trail_estimator trail_sensors)
# Its own executable: it replaces the global allocator, which the sanitizers forbid.
if(NOT TRAIL_SANITIZE)
  trail_add_test(test_estimator_alloc
    SOURCES test_estimator_alloc.cpp ${PROJECT_SOURCE_DIR}/tests/support/alloc_hooks.cpp
    LIBS trail_estimator trail_sensors)
endif()

# The real recording in rio mode through `trail_odom run` (issue 7). Its own executable and
# main: it exits 77 (skipped) with a message when ../shared/data/real/ holds no recording.
if(TARGET trail_sensors_bag AND TARGET trail_odom)
  add_executable(test_real_rio test_real_rio.cpp)
  trail_configure_target(test_real_rio)
  target_include_directories(test_real_rio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(test_real_rio PRIVATE Catch2::Catch2 trail_sensors_bag)
  target_compile_definitions(test_real_rio PRIVATE
    TRAIL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TRAIL_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    TRAIL_TEST_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}"
    TRAIL_ODOM_BIN="$<TARGET_FILE:trail_odom>")
  add_dependencies(test_real_rio trail_odom)
  if(TRAIL_SANITIZE)  # GCC 12 under ASan: false maybe-uninitialized inside libstdc++'s std::regex
    target_compile_options(test_real_rio PRIVATE -Wno-error=maybe-uninitialized)
  endif()
  add_test(NAME test_real_rio:rio_real_recording COMMAND test_real_rio)
  set_tests_properties(test_real_rio:rio_real_recording PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS "real")
endif()
