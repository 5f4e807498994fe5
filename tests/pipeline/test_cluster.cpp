// The unit hand-out of distributed runs, in a single process (the MPI path
// is tested end to end by the mpirun tests of test_run.cpp).
#include <gtest/gtest.h>

#include "grainmesh/errors.hpp"
#include "grainmesh/pipeline/cluster.hpp"

namespace grainmesh {
namespace {

TEST(Cluster, WithoutAnMpiLauncherTheProcessIsRankZeroOfOne) {
  const Cluster& world = Cluster::world();
  EXPECT_EQ(world.rank(), 0);
  EXPECT_EQ(world.size(), 1);
  EXPECT_TRUE(world.isCoordinator());
  EXPECT_FALSE(world.distributed());
  EXPECT_EQ(world.broadcast("text"), "text");
  world.barrier();  // returns at once
}

TEST(Cluster, UnitsAreHandedOutLargestCostFirstTiesInListOrder) {
  const std::vector<int64_t> units{10, 11, 12, 13, 14};
  const std::vector<double> costs{1.0, 5.0, 1.0, 7.0, 5.0};
  EXPECT_EQ(handOutOrder(units, costs), (std::vector<int64_t>{13, 11, 14, 10, 12}));
  EXPECT_THROW(handOutOrder(units, std::vector<double>{1.0}), Error);
}

TEST(Cluster, ASingleProcessRunsEveryUnitOnceInHandOutOrder) {
  const std::vector<int64_t> units{3, 1, 2};
  const std::vector<double> costs{0.5, 2.0, 1.0};
  std::vector<int64_t> ran;
  const HandOutStats stats =
      handOutUnits(Cluster::world(), units, costs, [&](int64_t unit) { ran.push_back(unit); });
  EXPECT_EQ(ran, (std::vector<int64_t>{1, 2, 3}));
  EXPECT_EQ(stats.unitsHere, 3);
  EXPECT_GE(stats.busySeconds, 0.0);
}

TEST(Cluster, AnErrorInAUnitPropagates) {
  const std::vector<int64_t> units{0, 1};
  const std::vector<double> costs{1.0, 1.0};
  EXPECT_THROW(
      handOutUnits(Cluster::world(), units, costs, [](int64_t) { throw InputError("bad unit"); }),
      InputError);
}

}  // namespace
}  // namespace grainmesh
