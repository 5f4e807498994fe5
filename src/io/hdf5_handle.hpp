#pragma once
// Small RAII owner for HDF5 ids, and a global lock: Debian's libhdf5 is built
// without thread safety, so every HDF5 call in grainmesh holds hdf5Mutex().
#include <hdf5.h>

#include <mutex>
#include <utility>

namespace grainmesh::detail {

std::recursive_mutex& hdf5Mutex();

// Silences HDF5's own error printing once; grainmesh reports errors itself.
void quietHdf5Errors();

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

}  // namespace grainmesh::detail
