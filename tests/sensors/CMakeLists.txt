trail_add_test(test_sensors
  SOURCES test_scene.cpp test_trajectory.cpp test_simulator.cpp test_dataset.cpp
  LIBS trail_sensors)
