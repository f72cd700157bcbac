# Tests of trail_sensors_bag; only when the optional target is built (sensors/bag/).
if(NOT TARGET trail_sensors_bag)
  message(STATUS "tests/sensors_bag: skipped (trail_sensors_bag is not built)")
  return()
endif()
trail_add_test(test_sensors_bag
  SOURCES test_messages.cpp test_bag_reader.cpp test_bag_input.cpp test_mcap.cpp test_real_bag.cpp
  LIBS trail_sensors_bag zstd)  # zstd: the tests compress a bag file whole, as rosbag2 can
