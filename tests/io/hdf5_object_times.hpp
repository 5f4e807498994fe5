#pragma once
// Counts the objects of an HDF5 file (groups and datasets, the root group
// included) that carry creation or modification times: HDF5 stamps them by
// default, which makes the same data written twice differ in a few bytes.
#include <hdf5.h>

#include <filesystem>

namespace grainmesh::testing {

inline int countTimedHdf5Objects(const std::filesystem::path& path) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return -1;
  int timed = 0;
  const auto visit = [](hid_t, const char*, const H5O_info_t* info, void* data) -> herr_t {
    if (info->ctime != 0 || info->mtime != 0) ++*static_cast<int*>(data);
    return 0;
  };
  const herr_t status = H5Ovisit2(file, H5_INDEX_NAME, H5_ITER_NATIVE, visit, &timed, H5O_INFO_TIME);
  H5Fclose(file);
  return status < 0 ? -1 : timed;
}

}  // namespace grainmesh::testing
