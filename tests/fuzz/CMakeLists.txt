# Fuzz targets of the readers (issue 7, "Robustness"). Each fuzz_<name>.cpp defines
# LLVMFuzzerTestOneInput; seeds are in corpus/<name>/, inputs that once crashed in
# regressions/<name>/.
#
#   normal build:      replay_<name> (the same source + replay_main.cpp) runs every corpus
#                      and regression file once; ctest `fuzz:replay_<name>`.
#   -DTRAIL_FUZZ=ON:   (clang only) fuzz_<name> linked with libFuzzer, ASan and UBSan, and
#                      the libraries under test instrumented; scripts/fuzz.sh runs them.
#                      fuzz_make_corpus rewrites corpus/ (small seeds written by our own
#                      writers; run it only when a format changes).
option(TRAIL_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)

set(_fuzz_targets ply csv meta_yaml scene_yaml)
set(_fuzz_libs_ply trail_sensors)
set(_fuzz_libs_csv trail_sensors)
set(_fuzz_libs_meta_yaml trail_sensors)
set(_fuzz_libs_scene_yaml trail_sensors)
if(TARGET trail_sensors_bag)
  list(APPEND _fuzz_targets bag_config messages pointcloud2 ros1_bag mcap_bag)
  foreach(t bag_config messages pointcloud2 ros1_bag mcap_bag)
    set(_fuzz_libs_${t} trail_sensors_bag)
  endforeach()
else()
  message(STATUS "tests/fuzz: bag targets skipped (trail_sensors_bag is not built)")
endif()

if(TRAIL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TRAIL_FUZZ=ON needs clang (libFuzzer): configure with "
                        "-DCMAKE_CXX_COMPILER=clang++ (scripts/fuzz.sh does)")
  endif()
  # Coverage and sanitizers in the code under test, not only in the harness.
  set(_fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                  -fno-omit-frame-pointer -g)
  foreach(lib trail_sensors trail_sensors_bag)
    if(TARGET ${lib})
      target_compile_options(${lib} PRIVATE ${_fuzz_flags})
      target_link_options(${lib} INTERFACE -fsanitize=address,undefined)
    endif()
  endforeach()
endif()

foreach(t ${_fuzz_targets})
  add_executable(replay_${t} fuzz_${t}.cpp replay_main.cpp)
  trail_configure_target(replay_${t})
  target_include_directories(replay_${t} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(replay_${t} PRIVATE ${_fuzz_libs_${t}})
  add_test(NAME fuzz:replay_${t}
           COMMAND replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t}
                   ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t})
  set_tests_properties(fuzz:replay_${t} PROPERTIES TIMEOUT 120 LABELS "fuzz")
  if(TRAIL_FUZZ)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    trail_configure_target(fuzz_${t})
    target_include_directories(fuzz_${t} PRIVATE ${PROJECT_SOURCE_DIR})
    target_compile_options(fuzz_${t} PRIVATE ${_fuzz_flags})
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(fuzz_${t} PRIVATE ${_fuzz_libs_${t}})
  endif()
endforeach()

if(TRAIL_FUZZ AND TARGET trail_sensors_bag)
  add_executable(fuzz_make_corpus make_corpus.cpp)
  trail_configure_target(fuzz_make_corpus)
  target_include_directories(fuzz_make_corpus PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_make_corpus PRIVATE trail_sensors_bag)
endif()
