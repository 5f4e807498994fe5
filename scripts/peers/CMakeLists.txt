# Peer comparison (issue 5, Fig. 7 of the paper): plain Laplacian smoothing +
# meshoptimizer quadric decimation per facet, for the benchmark suite (scripts/bench/bench.py).
# Included from the top CMakeLists.txt only when meshoptimizer is found.
add_executable(grainmesh_peer_meshopt meshopt_peer.cpp)
target_link_libraries(grainmesh_peer_meshopt PRIVATE grainmesh::core meshoptimizer::meshoptimizer CLI11::CLI11)
