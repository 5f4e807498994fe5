#pragma once
// The ranks of a distributed run (issue 8): `mpirun -np N grainmesh run` or
// `srun grainmesh run` inside a Slurm allocation. Built with MPI
// (GRAINMESH_MPI) and started by an MPI launcher, the process is one rank of
// the job; otherwise it is a single process, rank 0 of 1, and nothing here
// touches MPI. Only src/pipeline/cluster.cpp includes <mpi.h>.
//
// Waiting ranks poll with short sleeps instead of MPI's spinning waits, so a
// rank that waits for rank 0 (e.g. during the glue pass) leaves its core to
// the others.
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace grainmesh {

class Cluster {
 public:
  // This process's job, as initialiseCluster found it (a single process
  // before that).
  static const Cluster& world();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool isCoordinator() const { return rank_ == 0; }
  bool distributed() const { return size_ > 1; }
  // False when MPI gave too little thread support for rank 0 to hand out
  // units from a thread while it works; it then only hands out.
  bool rankZeroWorks() const { return rankZeroWorks_; }

  // Every rank waits until all have arrived.
  void barrier() const;
  // Rank 0's `value`, on every rank.
  std::string broadcast(const std::string& value) const;

 private:
  friend const Cluster& initialiseCluster(int& argc, char**& argv);
  int rank_ = 0, size_ = 1;
  bool rankZeroWorks_ = true;
};

// True when this binary was built with MPI support.
bool clusterSupportBuilt();

// Called once at the start of main: joins the MPI job when MPI support is
// built in and an MPI launcher started this process (OMPI_COMM_WORLD_SIZE,
// PMIX_RANK or PMI_RANK in the environment). Throws ResourceError when MPI
// cannot start.
const Cluster& initialiseCluster(int& argc, char**& argv);
// Called once at the end of main (no effect for a single process).
void finaliseCluster();
// Ends every rank of the job with `exitCode` (after an error on one rank);
// for a single process it returns and the caller exits as usual.
void abortCluster(int exitCode);

struct HandOutStats {
  int64_t unitsHere = 0;   // units run on this rank
  double busySeconds = 0;  // this rank's time inside `run`
};

// Runs every unit of `units` exactly once somewhere in the job and returns
// on every rank when all have finished (collective: every rank calls it with
// the same units and costs). Units are handed out one at a time, largest
// estimated cost first, to whichever rank is free, so one slow unit does not
// hold the rest; rank 0 hands them out from a thread of its own and works
// too. `run` must not use MPI. An exception from `run` propagates (the CLI
// then aborts the job).
HandOutStats handOutUnits(const Cluster& cluster, std::span<const int64_t> units,
                          std::span<const double> costs,
                          const std::function<void(int64_t unit)>& run);

// Units in the order they are handed out: descending cost, ties by position.
std::vector<int64_t> handOutOrder(std::span<const int64_t> units, std::span<const double> costs);

}  // namespace grainmesh
