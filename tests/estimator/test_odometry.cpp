// End-to-end odometry tests on short simulated sequences (filled in below).
#include <catch2/catch.hpp>
