# Smoke test of the evaluation suite: `trail_odom bench-suite --quick` (one seed, 8 s
# sequences, a subset of k and eta) must complete every run and write outputs that parse.
# It asserts nothing about accuracy or speed; those are reported by the full suite.
add_test(NAME suite:bench_suite_quick
  COMMAND ${CMAKE_COMMAND}
    -DTRAIL_ODOM=$<TARGET_FILE:trail_odom>
    -DOUT=${CMAKE_CURRENT_BINARY_DIR}/bench_suite_quick
    -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_suite_smoke.cmake)
# Release: ~25 s at -j2. Under the sanitizers (scripts/test-sanitize.sh) its 92 estimator runs
# take ~15 min, so the limit grows with them.
if(TRAIL_SANITIZE)
  set(trail_suite_smoke_timeout 2400)
else()
  set(trail_suite_smoke_timeout 420)
endif()
set_tests_properties(suite:bench_suite_quick PROPERTIES TIMEOUT ${trail_suite_smoke_timeout} LABELS "suite;smoke")

# The demo's outputs and its printing of the notes (passed checks folded unless --verbose).
add_test(NAME tools:demo_smoke
  COMMAND ${CMAKE_COMMAND}
    -DTRAIL_ODOM=$<TARGET_FILE:trail_odom>
    -DOUT=${CMAKE_CURRENT_BINARY_DIR}/demo_smoke
    -P ${CMAKE_CURRENT_SOURCE_DIR}/demo_smoke.cmake)
set_tests_properties(tools:demo_smoke PROPERTIES TIMEOUT 600 LABELS "smoke")

# The config/*.yaml presets load through run's loaders (tools/run_support.cpp built in).
trail_add_test(test_presets SOURCES test_presets.cpp ${PROJECT_SOURCE_DIR}/tools/run_support.cpp
               LIBS trail_estimator yaml-cpp $<TARGET_NAME_IF_EXISTS:trail_sensors_bag>)
target_compile_definitions(test_presets PRIVATE $<$<TARGET_EXISTS:trail_sensors_bag>:TRAIL_HAVE_BAG=1>)
