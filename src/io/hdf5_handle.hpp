#pragma once
// Small RAII owner for HDF5 ids, and a global lock: every HDF5 call in
// grainmesh holds hdf5Mutex() (through Hdf5Lock), so the library is used as if
// it were built without thread safety.
#include <hdf5.h>

#include <mutex>
#include <utility>

namespace grainmesh::detail {

std::recursive_mutex& hdf5Mutex();

// Silences HDF5's own error printing for the calling thread; grainmesh
// reports errors itself. Debian's libhdf5 is built thread-safe, which makes
// error stacks, and whether they are printed, per thread: a writer thread's
// failed write (disk full) printed HDF5's whole stack to stderr.
void quietHdf5Errors();

// Holds hdf5Mutex() and quiets the calling thread's HDF5 errors. On release
// it clears the thread's error stack: a thread that ends with entries on it
// leaks their messages (LeakSanitizer: H5MM_xstrdup).
class Hdf5Lock {
 public:
  Hdf5Lock() : lock_(hdf5Mutex()) { quietHdf5Errors(); }
  ~Hdf5Lock() { H5Eclear2(H5E_DEFAULT); }
  Hdf5Lock(const Hdf5Lock&) = delete;
  Hdf5Lock& operator=(const Hdf5Lock&) = delete;

 private:
  std::lock_guard<std::recursive_mutex> lock_;
};

class H5Id {
 public:
  H5Id() = default;
  explicit H5Id(hid_t id) : id_(id) {}
  H5Id(const H5Id&) = delete;
  H5Id& operator=(const H5Id&) = delete;
  H5Id(H5Id&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)) {}
  H5Id& operator=(H5Id&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  ~H5Id() { reset(); }
  // Closes the id; returns false if HDF5 reported an error (e.g. a failed flush).
  bool reset() {
    bool ok = true;
    if (id_ >= 0 && H5Iis_valid(id_) > 0) ok = H5Idec_ref(id_) >= 0;
    id_ = H5I_INVALID_HID;
    return ok;
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  operator hid_t() const { return id_; }

 private:
  hid_t id_ = H5I_INVALID_HID;
};

// A creation property list (H5P_FILE_CREATE, H5P_GROUP_CREATE,
// H5P_DATASET_CREATE) without object times: HDF5 otherwise stamps every
// object with the second it was written, so the same surface written twice
// differed in a few bytes, and a resumed run's outputs were not
// byte-identical to an uninterrupted run's.
inline H5Id untimedCreation(hid_t listClass) {
  H5Id list(H5Pcreate(listClass));
  H5Pset_obj_track_times(list, false);
  return list;
}

}  // namespace grainmesh::detail
