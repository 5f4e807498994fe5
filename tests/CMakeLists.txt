# One test binary (linking is the slow part), tests mirror src/ one folder per stage.
find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
add_executable(grainmesh_tests ${test_sources} ${CMAKE_CURRENT_SOURCE_DIR}/test_support.cpp)
target_include_directories(grainmesh_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_include_directories(grainmesh_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(grainmesh_tests PRIVATE grainmesh::core GTest::gtest_main GTest::gmock
                      ${HDF5_C_LIBRARIES} TIFF::TIFF nlohmann_json::nlohmann_json)
add_dependencies(grainmesh_tests grainmesh)
target_compile_definitions(grainmesh_tests PRIVATE
  GRAINMESH_CLI="$<TARGET_FILE:grainmesh>"
  GRAINMESH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GRAINMESH_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
if(GRAINMESH_SANITIZE)
  # Open MPI's dlopen'ed components leak at exit in ways LSan cannot name;
  # the MPI tests turn leak checks off for their ranks (test_run.cpp).
  target_compile_definitions(grainmesh_tests PRIVATE GRAINMESH_SANITIZED=1)
endif()
gtest_discover_tests(grainmesh_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The Slurm scripts for real, on a one-node cluster on this machine (issue 8):
# installs and starts Slurm as root, runs MPI and job-array jobs, compares the
# outputs with a single-process run. Skipped (77) without root or with
# GRAINMESH_SKIP_SLURM_TEST=1; not under the sanitizers (MPI jobs of an ASan binary).
if(NOT GRAINMESH_SANITIZE)
  add_test(NAME SlurmLocal.MpiAndJobArrayRunsGiveTheSingleProcessOutputs
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/slurm/test_local.sh --binary $<TARGET_FILE:grainmesh>)
  set_tests_properties(SlurmLocal.MpiAndJobArrayRunsGiveTheSingleProcessOutputs PROPERTIES
                       TIMEOUT 1500 SKIP_RETURN_CODE 77)
endif()
