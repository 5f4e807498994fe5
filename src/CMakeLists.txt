# grainmesh::core: every stage as a library; grainmesh: the CLI on top of it.
# Sources are globbed per stage folder so a new file needs no edit here.
set(GRAINMESH_STAGES util io volume mesh interpolate extract simplify verify pipeline)
set(core_sources)
foreach(stage IN LISTS GRAINMESH_STAGES)
  file(GLOB stage_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*.cpp)
  list(APPEND core_sources ${stage_sources})
endforeach()

add_library(grainmesh_core STATIC ${core_sources})
add_library(grainmesh::core ALIAS grainmesh_core)
target_include_directories(grainmesh_core PUBLIC ${PROJECT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(grainmesh_core SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(grainmesh_core PRIVATE ${HDF5_DEFINITIONS})
target_link_libraries(grainmesh_core
  PUBLIC TBB::tbb spdlog::spdlog fmt::fmt Threads::Threads
  PRIVATE OpenVDB::openvdb ${HDF5_C_LIBRARIES} TIFF::TIFF PNG::PNG
          tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json
          draco::draco PkgConfig::LMDB)

if(GRAINMESH_MPI AND MPI_CXX_FOUND)
  # Only pipeline/cluster.cpp includes <mpi.h>: MPI's flags go to it alone, so
  # switching MPI on or off recompiles one file.
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/pipeline/cluster.cpp PROPERTIES
    COMPILE_DEFINITIONS GRAINMESH_HAVE_MPI
    INCLUDE_DIRECTORIES "${MPI_CXX_INCLUDE_DIRS}"
    COMPILE_OPTIONS "${MPI_CXX_COMPILE_OPTIONS}")
  target_link_libraries(grainmesh_core PRIVATE ${MPI_CXX_LIBRARIES})
endif()

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(grainmesh ${cli_sources})
target_include_directories(grainmesh PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grainmesh PRIVATE grainmesh::core CLI11::CLI11 nlohmann_json::nlohmann_json)
