# trail_sensors_bag: ROS 1 (.bag) and ROS 2 (.db3, .mcap) recordings -> sensors types. A target of
# its own so that trail_sensors, and everything built on it, links no ROS (DESIGN.md
# section 2). Optional: without the Debian packages the rest of the build goes on.
#
# ROS 1 goes through Debian's librosbag-storage-dev. Its pkg-config file names a
# `pluginlib` package that does not exist on Debian, and its bag.h includes the ROS 2
# pluginlib/class_loader headers, which live in per-package include folders; so headers and
# libraries are found one by one. ROS 2 bags are sqlite3 databases of CDR bytes
# (libsqlite3-dev, libfastcdr-dev); MCAP files are read by our own code, chunks decompressed
# with libzstd-dev / liblz4-dev. Every dependency is PRIVATE: the public headers of this
# target include no ROS, boost, sqlite, fastcdr, zstd or lz4 header.
option(TRAIL_WITH_BAG "Build trail_sensors_bag (ROS bag input) when its packages are found" ON)
if(NOT TRAIL_WITH_BAG)
  message(STATUS "trail_sensors_bag: not built (TRAIL_WITH_BAG=OFF)")
  return()
endif()

set(_bag_missing "")
macro(_trail_bag_path var header)
  find_path(${var} ${header} PATH_SUFFIXES ${ARGN})
  if(NOT ${var})
    list(APPEND _bag_missing "${header}")
  endif()
endmacro()
macro(_trail_bag_lib var name)
  find_library(${var} ${name})
  if(NOT ${var})
    list(APPEND _bag_missing "lib${name}")
  endif()
endmacro()

_trail_bag_path(TRAIL_ROSBAG_INCLUDE_DIR rosbag/bag.h)
_trail_bag_path(TRAIL_ROSCPP_SER_INCLUDE_DIR ros/serialization.h)
_trail_bag_path(TRAIL_CONSOLE_BRIDGE_INCLUDE_DIR console_bridge/console.h)
_trail_bag_path(TRAIL_PLUGINLIB_INCLUDE_DIR pluginlib/class_loader.hpp pluginlib)
_trail_bag_path(TRAIL_CLASS_LOADER_INCLUDE_DIR class_loader/multi_library_class_loader.hpp class_loader)
_trail_bag_path(TRAIL_RCPPUTILS_INCLUDE_DIR rcpputils/shared_library.hpp rcpputils)
_trail_bag_path(TRAIL_RCUTILS_INCLUDE_DIR rcutils/shared_library.h rcutils)
_trail_bag_path(TRAIL_AMENT_INDEX_INCLUDE_DIR ament_index_cpp/get_package_prefix.hpp ament_index_cpp)
_trail_bag_path(TRAIL_BOOST_INCLUDE_DIR boost/shared_ptr.hpp)
_trail_bag_path(TRAIL_SQLITE3_INCLUDE_DIR sqlite3.h)
_trail_bag_path(TRAIL_FASTCDR_INCLUDE_DIR fastcdr/Cdr.h)
_trail_bag_path(TRAIL_ZSTD_INCLUDE_DIR zstd.h)
_trail_bag_path(TRAIL_LZ4_INCLUDE_DIR lz4frame.h)
_trail_bag_lib(TRAIL_ROSBAG_STORAGE_LIB rosbag_storage)
_trail_bag_lib(TRAIL_ROSCPP_SERIALIZATION_LIB roscpp_serialization)
_trail_bag_lib(TRAIL_ROSTIME_LIB rostime)
_trail_bag_lib(TRAIL_CPP_COMMON_LIB cpp_common)
_trail_bag_lib(TRAIL_CONSOLE_BRIDGE_LIB console_bridge)
_trail_bag_lib(TRAIL_BOOST_FILESYSTEM_LIB boost_filesystem)
_trail_bag_lib(TRAIL_SQLITE3_LIB sqlite3)
_trail_bag_lib(TRAIL_FASTCDR_LIB fastcdr)
_trail_bag_lib(TRAIL_ZSTD_LIB zstd)
_trail_bag_lib(TRAIL_LZ4_LIB lz4)

if(_bag_missing)
  message(STATUS "trail_sensors_bag: not built (missing: ${_bag_missing}); install "
                 "librosbag-storage-dev libfastcdr-dev libsqlite3-dev libzstd-dev liblz4-dev (scripts/install-deps.sh) "
                 "to read ROS bags")
  return()
endif()
message(STATUS "trail_sensors_bag: ROS 1 bags via ${TRAIL_ROSBAG_STORAGE_LIB}, ROS 2 .db3 via "
               "${TRAIL_SQLITE3_LIB} + ${TRAIL_FASTCDR_LIB}, MCAP via ${TRAIL_ZSTD_LIB} + ${TRAIL_LZ4_LIB}")

trail_add_library(trail_sensors_bag
  SOURCES bag_config.cpp messages.cpp cloud.cpp bag_reader.cpp ros1_bag.cpp ros2_bag.cpp
          mcap_bag.cpp mcap_writer.cpp bag_writer.cpp convert.cpp
  DEPS trail_sensors
  PRIVATE_DEPS yaml-cpp ${TRAIL_ROSBAG_STORAGE_LIB} ${TRAIL_ROSCPP_SERIALIZATION_LIB}
               ${TRAIL_ROSTIME_LIB} ${TRAIL_CPP_COMMON_LIB} ${TRAIL_CONSOLE_BRIDGE_LIB}
               ${TRAIL_BOOST_FILESYSTEM_LIB} ${TRAIL_SQLITE3_LIB} ${TRAIL_FASTCDR_LIB}
               ${TRAIL_ZSTD_LIB} ${TRAIL_LZ4_LIB})
target_include_directories(trail_sensors_bag SYSTEM PRIVATE
  ${TRAIL_ROSBAG_INCLUDE_DIR} ${TRAIL_ROSCPP_SER_INCLUDE_DIR} ${TRAIL_CONSOLE_BRIDGE_INCLUDE_DIR}
  ${TRAIL_PLUGINLIB_INCLUDE_DIR} ${TRAIL_CLASS_LOADER_INCLUDE_DIR} ${TRAIL_RCPPUTILS_INCLUDE_DIR}
  ${TRAIL_RCUTILS_INCLUDE_DIR} ${TRAIL_AMENT_INDEX_INCLUDE_DIR} ${TRAIL_BOOST_INCLUDE_DIR}
  ${TRAIL_SQLITE3_INCLUDE_DIR} ${TRAIL_FASTCDR_INCLUDE_DIR} ${TRAIL_ZSTD_INCLUDE_DIR}
  ${TRAIL_LZ4_INCLUDE_DIR})
