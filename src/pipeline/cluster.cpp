#include "grainmesh/pipeline/cluster.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <exception>
#include <numeric>
#include <thread>

#include "grainmesh/errors.hpp"

#ifdef GRAINMESH_HAVE_MPI
// The C API only: the deprecated C++ bindings do not compile warning-free.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace grainmesh {

namespace {

Cluster& mutableWorld() {
  static Cluster world;
  return world;
}

bool launchedByMpi() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"}) {
    if (std::getenv(name)) return true;
  }
  return false;
}

#ifdef GRAINMESH_HAVE_MPI
bool mpiStarted = false;

constexpr int kTagRequest = 701;  // worker -> rank 0: give me a unit
constexpr int kTagUnit = 702;     // rank 0 -> worker: the unit, or -1 (none left)

void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw ResourceError(fmt::format("MPI: {} failed (error {})", what, rc));
}

// MPI's blocking waits spin; a rank waiting minutes for rank 0 would hold a
// core. Test with growing sleeps instead (at most 5 ms of extra latency).
MPI_Status politeWait(MPI_Request& request) {
  MPI_Status status{};
  auto pause = std::chrono::microseconds(20);
  for (;;) {
    int done = 0;
    check(MPI_Test(&request, &done, &status), "MPI_Test");
    if (done) return status;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::microseconds(5000));
  }
}
#endif

}  // namespace

const Cluster& Cluster::world() {
  return mutableWorld();
}

bool clusterSupportBuilt() {
#ifdef GRAINMESH_HAVE_MPI
  return true;
#else
  return false;
#endif
}

const Cluster& initialiseCluster(int& argc, char**& argv) {
  Cluster& world = mutableWorld();
#ifdef GRAINMESH_HAVE_MPI
  if (launchedByMpi() && !mpiStarted) {
    int provided = 0;
    if (MPI_Init_thread(&argc, &argv, MPI_THREAD_MULTIPLE, &provided) != MPI_SUCCESS) {
      throw ResourceError("MPI_Init_thread failed: cannot join the MPI job");
    }
    mpiStarted = true;
    MPI_Comm_rank(MPI_COMM_WORLD, &world.rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &world.size_);
    // Rank 0's hand-out thread calls MPI while its main thread works.
    world.rankZeroWorks_ = provided >= MPI_THREAD_SERIALIZED;
    if (!world.rankZeroWorks_ && world.rank_ == 0 && world.size_ > 1) {
      spdlog::warn("MPI gives no thread support ({}): rank 0 only hands out units", provided);
    }
  }
#else
  (void)argc;
  (void)argv;
  if (launchedByMpi()) {
    spdlog::warn(
        "started by an MPI launcher, but this grainmesh was built without MPI: every process runs "
        "alone");
  }
#endif
  return world;
}

void finaliseCluster() {
#ifdef GRAINMESH_HAVE_MPI
  if (!mpiStarted) return;
  mutableWorld().barrier();
  MPI_Finalize();
  mpiStarted = false;
#endif
}

void abortCluster(int exitCode) {
#ifdef GRAINMESH_HAVE_MPI
  if (mpiStarted && mutableWorld().size() > 1) MPI_Abort(MPI_COMM_WORLD, exitCode);
#else
  (void)exitCode;
#endif
}

void Cluster::barrier() const {
#ifdef GRAINMESH_HAVE_MPI
  if (!mpiStarted || size_ == 1) return;
  MPI_Request request;
  check(MPI_Ibarrier(MPI_COMM_WORLD, &request), "MPI_Ibarrier");
  politeWait(request);
#endif
}

std::string Cluster::broadcast(const std::string& value) const {
#ifdef GRAINMESH_HAVE_MPI
  if (!mpiStarted || size_ == 1) return value;
  int64_t length = static_cast<int64_t>(value.size());
  MPI_Request request;
  check(MPI_Ibcast(&length, 1, MPI_INT64_T, 0, MPI_COMM_WORLD, &request), "MPI_Ibcast");
  politeWait(request);
  std::string received = rank_ == 0 ? value : std::string(static_cast<size_t>(length), '\0');
  if (length > 0) {
    check(MPI_Ibcast(received.data(), static_cast<int>(length), MPI_CHAR, 0, MPI_COMM_WORLD,
                     &request),
          "MPI_Ibcast");
    politeWait(request);
  }
  return received;
#else
  return value;
#endif
}

std::vector<int64_t> handOutOrder(std::span<const int64_t> units, std::span<const double> costs) {
  if (units.size() != costs.size()) throw Error("handOutOrder: one cost per unit expected");
  std::vector<size_t> position(units.size());
  std::iota(position.begin(), position.end(), size_t{0});
  std::stable_sort(position.begin(), position.end(),
                   [&](size_t a, size_t b) { return costs[a] > costs[b]; });
  std::vector<int64_t> order;
  order.reserve(units.size());
  for (size_t p : position) order.push_back(units[p]);
  return order;
}

HandOutStats handOutUnits(const Cluster& cluster, std::span<const int64_t> units,
                          std::span<const double> costs,
                          const std::function<void(int64_t unit)>& run) {
  const std::vector<int64_t> order = handOutOrder(units, costs);
  HandOutStats stats;
  auto runHere = [&](int64_t unit) {
    const auto start = std::chrono::steady_clock::now();
    run(unit);
    stats.busySeconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ++stats.unitsHere;
  };
  if (!cluster.distributed()) {
    for (int64_t unit : order) runHere(unit);
    return stats;
  }
#ifdef GRAINMESH_HAVE_MPI
  if (cluster.isCoordinator()) {
    std::atomic<size_t> next{0};
    // The hand-out thread answers every worker until each has been told
    // that nothing is left; it is the only thread of rank 0 calling MPI.
    std::exception_ptr handOutError;
    std::thread handOut([&] {
      try {
        int finished = 0;
        while (finished < cluster.size() - 1) {
          int64_t request = 0;
          MPI_Request pending;
          check(MPI_Irecv(&request, 1, MPI_INT64_T, MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &pending),
                "MPI_Irecv");
          const MPI_Status status = politeWait(pending);
          const size_t taken = next.fetch_add(1);
          const int64_t reply = taken < order.size() ? order[taken] : -1;
          check(MPI_Send(&reply, 1, MPI_INT64_T, status.MPI_SOURCE, kTagUnit, MPI_COMM_WORLD), "MPI_Send");
          if (reply < 0) ++finished;
        }
      } catch (...) {
        handOutError = std::current_exception();
        next.store(order.size());
      }
    });
    // A unit failing here (or an interruption at its boundary) hands out
    // nothing more: the workers finish the units they hold, are told that
    // nothing is left, and the thread ends before the error goes on (the
    // CLI then ends the job).
    std::exception_ptr workError;
    if (cluster.rankZeroWorks()) {
      try {
        for (size_t taken = next.fetch_add(1); taken < order.size(); taken = next.fetch_add(1))
          runHere(order[taken]);
      } catch (...) {
        workError = std::current_exception();
        next.store(order.size());
      }
    }
    handOut.join();
    if (workError) std::rethrow_exception(workError);
    if (handOutError) std::rethrow_exception(handOutError);
  } else {
    for (;;) {
      int64_t request = 1, reply = -1;
      MPI_Request pending;
      check(MPI_Isend(&request, 1, MPI_INT64_T, 0, kTagRequest, MPI_COMM_WORLD, &pending),
            "MPI_Isend");
      politeWait(pending);
      check(MPI_Irecv(&reply, 1, MPI_INT64_T, 0, kTagUnit, MPI_COMM_WORLD, &pending), "MPI_Irecv");
      politeWait(pending);
      if (reply < 0) break;
      runHere(reply);
    }
  }
  cluster.barrier();
#endif
  return stats;
}

}  // namespace grainmesh
