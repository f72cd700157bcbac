include(GNUInstallDirs)

# One place for the language standard, warnings and sanitizers of every trail-odom target.
function(trail_configure_target target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror)
  if(TRAIL_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  endif()
endfunction()

# Public headers are installed under <prefix>/include/trail_odom/<folder>/, so that
#   #include "estimator/estimator.hpp"
# reads the same in-tree and against an installed copy.
set(TRAIL_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/trail_odom)
set(TRAIL_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/trail_odom)

# trail_add_library(NAME SOURCES... [DEPS public libs...] [PRIVATE_DEPS libs...]
#                   [HEADERS public headers...])
#
# NAME must be trail_<x>. Besides the target it defines the alias trail_odom::<x> (the name
# an installed package exports, so in-tree and installed consumers link the same name) and
# the install rules: the library joins the export set trail_odomTargets, and HEADERS
# (default: every *.hpp next to the CMakeLists.txt but *_impl.hpp) go to include/trail_odom/<folder>/,
# <folder> being the CMakeLists.txt's directory relative to the project root.
function(trail_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS;HEADERS" ${ARGN})
  if(NOT name MATCHES "^trail_(.+)$")
    message(FATAL_ERROR "trail_add_library: '${name}' must be named trail_<x>")
  endif()
  set(export_name ${CMAKE_MATCH_1})
  add_library(${name} ${ARG_SOURCES})
  add_library(trail_odom::${export_name} ALIAS ${name})
  trail_configure_target(${name})
  set_target_properties(${name} PROPERTIES EXPORT_NAME ${export_name})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${TRAIL_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})

  if(NOT ARG_HEADERS)
    file(GLOB ARG_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.hpp)
    # *_impl.hpp are a library's internal headers (estimator_impl.hpp, program_impl.hpp):
    # no installed header includes them.
    list(FILTER ARG_HEADERS EXCLUDE REGEX "_impl\\.hpp$")
  endif()
  file(RELATIVE_PATH folder ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  install(TARGETS ${name} EXPORT trail_odomTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${ARG_HEADERS} DESTINATION ${TRAIL_INSTALL_INCLUDEDIR}/${folder})
endfunction()

# trail_find_package(<find_package arguments>): find_package() for a dependency that the
# installed libraries carry (a public dependency, or a private one of a static library, which
# the consumer's link line still needs); trail_odomConfig.cmake repeats it as find_dependency.
# Dependencies of tools and tests use plain find_package().
macro(trail_find_package)
  find_package(${ARGV})
  set(_trail_dep_args ${ARGV})
  list(REMOVE_ITEM _trail_dep_args REQUIRED)
  string(REPLACE ";" " " _trail_dep_args "${_trail_dep_args}")
  set_property(GLOBAL APPEND_STRING PROPERTY TRAIL_PACKAGE_DEPENDENCIES
               "find_dependency(${_trail_dep_args})\n")
  unset(_trail_dep_args)
endmacro()

# trail_install_package(): the export set, trail_odomConfig.cmake and its version file.
# Called once at the end of the top-level CMakeLists.txt, after every trail_add_library.
function(trail_install_package)
  include(CMakePackageConfigHelpers)
  get_property(TRAIL_PACKAGE_DEPENDENCIES GLOBAL PROPERTY TRAIL_PACKAGE_DEPENDENCIES)
  install(EXPORT trail_odomTargets NAMESPACE trail_odom::
          FILE trail_odomTargets.cmake DESTINATION ${TRAIL_INSTALL_CMAKEDIR})
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/trail_odomConfig.cmake.in
    ${PROJECT_BINARY_DIR}/trail_odomConfig.cmake
    INSTALL_DESTINATION ${TRAIL_INSTALL_CMAKEDIR})
  # 0.x: no compatibility promised across minor versions.
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/trail_odomConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/trail_odomConfig.cmake
                ${PROJECT_BINARY_DIR}/trail_odomConfigVersion.cmake
                ${PROJECT_SOURCE_DIR}/cmake/FindCHOLMOD.cmake
          DESTINATION ${TRAIL_INSTALL_CMAKEDIR})
endfunction()
