trail_add_test(test_frontend
  SOURCES
    test_preprocess.cpp
    test_normals.cpp
    test_weighting.cpp
    test_radar_filter.cpp
    test_local_map.cpp
    test_rank_select.cpp
    test_sym3.cpp
  LIBS trail_frontend)
