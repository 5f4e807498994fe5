#!/usr/bin/python3
"""Peer baseline: VTK's usual label-map visualisation pipeline.

vtkDiscreteMarchingCubes over every region label -> vtkWindowedSincPolyDataFilter
-> vtkQuadricDecimation, written as a grainmesh PLY (docs/formats.md) so that
`grainmesh verify` can judge it. Run with Debian's /usr/bin/python3
(python3-vtk9 = VTK 9.1, python3-h5py).

Conversion to grainmesh conventions (what VTK does not give directly):
- Coordinates: the volume is padded by one layer of void (-1) so regions at the
  volume border get closed shells; VTK image point (i, j, k) is placed at voxel
  centre origin + (i-1, j-1, k-1) * spacing, so discrete MC's vertices sit on the
  midpoints between voxel centres, like `grainmesh extract`'s.
- Labels: discrete MC gives one closed shell per label L (cell scalar L). Its
  ComputeAdjacentScalars output is point data, but MC merges the coincident
  points of neighbouring shells, so one point cannot carry "the other label" of
  both shells. Instead each triangle vertex is mapped back to the grid edge it
  lies on (exactly one coordinate is half-integer) and the voxel at the other end
  is the adjacent label; a triangle takes the majority of its three vertices
  (ties: smallest). Its normal points out of L (checked), i.e. from L into A.
- Every interface appears in two shells: the copy from the lower label is kept
  (L < A, or A = void, flipped so the normal goes from -1 into L). Where three or
  more labels meet in a cube, the shells of different labels do not coincide, so
  this de-duplication leaves small cracks and overlaps: that is the pipeline's
  behaviour, and `grainmesh verify` reports it (open edges, intersections).
- Smoothing runs on the whole de-duplicated surface (shared points, so the
  interfaces stay connected). vtkQuadricDecimation drops cell data, so it runs
  per label pair (each pair's triangles decimated to its share of the target,
  then appended; points that coincide exactly are merged again). Pair borders
  are not locked: decimation moves them independently, which opens cracks
  between pairs.

Prints one JSON object (counts, timings excluding I/O) to stdout, and to
--stats-json when given.
"""
import argparse
import json
import os
import sys
import time

import h5py
import numpy as np
import vtk
from vtk.util import numpy_support as ns


def read_volume(path, dataset):
    with h5py.File(path, "r") as f:
        d = f[dataset]
        labels = np.asarray(d[...], dtype=np.int32)
        spacing = np.array(d.attrs["spacing"], dtype=float) if "spacing" in d.attrs else np.ones(3)
        origin = np.array(d.attrs["origin"], dtype=float) if "origin" in d.attrs else np.zeros(3)
    if labels.ndim != 3:
        sys.exit(f"vtk_peer: {path}:{dataset} has {labels.ndim} dimensions; expected 3 (z, y, x)")
    if (labels == -2).any():
        sys.exit(f"vtk_peer: {path} has unknown (-2) voxels; expected a fully segmented volume")
    # attributes are (z, y, x); VTK wants (x, y, z)
    return labels, spacing[::-1].copy(), origin[::-1].copy()


def polydata_arrays(poly):
    points = ns.vtk_to_numpy(poly.GetPoints().GetData()).astype(np.float64)
    cells = ns.vtk_to_numpy(poly.GetPolys().GetData())
    if cells.size and not (cells.reshape(-1, 4)[:, 0] == 3).all():
        sys.exit("vtk_peer: non-triangle cell in VTK output")
    return points, cells.reshape(-1, 4)[:, 1:].astype(np.int64)


def make_polydata(points, triangles):
    poly = vtk.vtkPolyData()
    pts = vtk.vtkPoints()
    pts.SetDataTypeToDouble()
    pts.SetData(ns.numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float64), deep=1))
    poly.SetPoints(pts)
    conn = np.hstack([np.full((len(triangles), 1), 3, np.int64), triangles.astype(np.int64)]).ravel()
    cells = vtk.vtkCellArray()
    cells.SetCells(len(triangles), ns.numpy_to_vtkIdTypeArray(conn, deep=1))
    poly.SetPolys(cells)
    return poly


def compact(points, triangles):
    used, inverse = np.unique(triangles.ravel(), return_inverse=True)
    return points[used], inverse.reshape(-1, 3)


def label_triangles(points, triangles, contour_label, padded, spacing, origin_padded):
    """Adjacent label of every triangle of L's shell (see module doc)."""
    q = (points - origin_padded) / spacing  # padded index space, x y z
    frac = q - np.floor(q)
    half = np.abs(frac - 0.5) < 1e-3
    if not (half.sum(axis=1) == 1).all():
        sys.exit("vtk_peer: a marching-cubes vertex is not on a grid edge midpoint (coordinate frame wrong?)")
    axis = np.argmax(half, axis=1)
    lo = np.rint(q).astype(np.int64)
    lo[np.arange(len(q)), axis] = np.floor(q[np.arange(len(q)), axis]).astype(np.int64)
    hi = lo.copy()
    hi[np.arange(len(q)), axis] += 1
    la = padded[lo[:, 2], lo[:, 1], lo[:, 0]]
    lb = padded[hi[:, 2], hi[:, 1], hi[:, 0]]
    L = contour_label[:, None]
    va, vb = la[triangles], lb[triangles]
    if not ((va == L) | (vb == L)).all():
        sys.exit("vtk_peer: a triangle vertex's grid edge does not touch its contour label")
    adj = np.where(va == L, vb, va)  # (t, 3)
    a0, a1, a2 = adj[:, 0], adj[:, 1], adj[:, 2]
    majority = np.where((a0 == a1) | (a0 == a2), a0, np.where(a1 == a2, a1, np.minimum(np.minimum(a0, a1), a2)))
    junction = ~((a0 == a1) & (a1 == a2))
    return majority, junction


def write_ply(path, points, triangles, labels):
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment vtk_peer.py (discrete MC + windowed sinc + quadric decimation)\n"
        f"element vertex {len(points)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(triangles)}\nproperty list uchar int vertex_indices\n"
        "property int label0\nproperty int label1\nend_header\n"
    )
    face = np.zeros(len(triangles), dtype=[("n", "u1"), ("v", "<i4", 3), ("l", "<i4", 2)])
    face["n"] = 3
    face["v"] = triangles
    face["l"] = labels
    tmp = f"{os.path.dirname(os.path.abspath(path))}/.{os.path.basename(path)}.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(np.ascontiguousarray(points, dtype="<f8").tobytes())
        f.write(face.tobytes())
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("volume", help="label volume (.h5, grainmesh layout)")
    ap.add_argument("-o", "--output", required=True, help="output mesh (.ply)")
    ap.add_argument("--dataset", default="/labels")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--target-triangles", type=int, default=0, help="total triangle count after decimation")
    g.add_argument("--reduction", type=float, default=None, help="vtkQuadricDecimation target reduction (0..1)")
    ap.add_argument("--iterations", type=int, default=20, help="windowed sinc iterations (VTK default 20)")
    ap.add_argument("--pass-band", type=float, default=0.1, help="windowed sinc pass band (VTK default 0.1)")
    ap.add_argument("--no-smooth", action="store_true")
    ap.add_argument("--no-decimate", action="store_true")
    ap.add_argument("--flying-edges", action="store_true", help="vtkDiscreteFlyingEdges3D instead of discrete MC")
    ap.add_argument("--stats-json")
    args = ap.parse_args()

    labels, spacing, origin = read_volume(args.volume, args.dataset)
    stats = {"method": "vtk", "vtk_version": vtk.vtkVersion.GetVTKVersion()}
    t_all = time.perf_counter()

    # 1. Discrete marching cubes over all region labels, void padding around.
    t = time.perf_counter()
    padded = np.pad(labels, 1, mode="constant", constant_values=-1)
    origin_padded = origin - spacing
    image = vtk.vtkImageData()
    image.SetDimensions(padded.shape[2], padded.shape[1], padded.shape[0])
    image.SetSpacing(*spacing)
    image.SetOrigin(*origin_padded)
    scalars = ns.numpy_to_vtk(padded.ravel(), deep=1, array_type=vtk.VTK_INT)
    image.GetPointData().SetScalars(scalars)
    region_labels = np.unique(labels)
    region_labels = region_labels[region_labels >= 0]
    mc = vtk.vtkDiscreteFlyingEdges3D() if args.flying_edges else vtk.vtkDiscreteMarchingCubes()
    mc.SetInputData(image)
    mc.SetNumberOfContours(len(region_labels))
    for i, value in enumerate(region_labels):
        mc.SetValue(i, float(value))
    mc.ComputeNormalsOff()
    mc.ComputeGradientsOff()
    mc.ComputeScalarsOn()
    mc.Update()
    points, triangles = polydata_arrays(mc.GetOutput())
    contour_label = np.rint(ns.vtk_to_numpy(mc.GetOutput().GetCellData().GetScalars())).astype(np.int32)
    stats["mc_triangles"] = int(len(triangles))
    stats["mc_seconds"] = time.perf_counter() - t

    # 2. Adjacent labels, de-duplication of shared interfaces, orientation.
    t = time.perf_counter()
    adjacent, junction = label_triangles(points, triangles, contour_label, padded, spacing, origin_padded)
    keep_upper = contour_label < adjacent
    keep_void = adjacent == -1
    keep = keep_upper | keep_void
    tri = triangles[keep].copy()
    pair = np.stack([np.minimum(contour_label, adjacent), np.maximum(contour_label, adjacent)], axis=1)[keep]
    flip = keep_void[keep]
    tri[flip] = tri[flip][:, [0, 2, 1]]  # normal from void (-1) into L
    stats["junction_triangles"] = int(junction.sum())
    stats["dropped_duplicates"] = int((~keep).sum())
    stats["kept_from_lower_label"] = int(keep_upper.sum())
    points, tri = compact(points, tri)
    stats["labelled_triangles"] = int(len(tri))
    stats["label_seconds"] = time.perf_counter() - t

    # 3. Windowed sinc smoothing of the whole surface.
    t = time.perf_counter()
    if not args.no_smooth:
        smoother = vtk.vtkWindowedSincPolyDataFilter()
        smoother.SetInputData(make_polydata(points, tri))
        smoother.SetNumberOfIterations(args.iterations)
        smoother.SetPassBand(args.pass_band)
        smoother.BoundarySmoothingOff()
        smoother.FeatureEdgeSmoothingOff()
        smoother.NonManifoldSmoothingOn()
        smoother.NormalizeCoordinatesOn()
        smoother.Update()
        spoints, stri = polydata_arrays(smoother.GetOutput())
        if not np.array_equal(stri, tri):
            sys.exit("vtk_peer: windowed sinc changed the triangles (expected points only)")
        points = spoints
    stats["smooth_seconds"] = time.perf_counter() - t

    # 4. Quadric decimation per label pair, appended, exact duplicates merged.
    t = time.perf_counter()
    target = args.target_triangles
    if args.reduction is not None:
        target = int(round((1 - args.reduction) * len(tri)))
    if args.no_decimate or target <= 0:
        out_points, out_tri, out_labels = points, tri, pair
    else:
        share = min(1.0, target / len(tri))
        pair_key = (pair[:, 0].astype(np.int64) << 32) | (pair[:, 1].astype(np.int64) & 0xFFFFFFFF)
        order = np.argsort(pair_key, kind="stable")
        keys, starts = np.unique(pair_key[order], return_index=True)
        ends = np.append(starts[1:], len(order))
        pts_list, tri_list, lab_list, offset = [], [], [], 0
        for s, e in zip(starts, ends):
            idx = order[s:e]
            ppts, ptri = compact(points, tri[idx])
            reduction = 1.0 - share
            if reduction > 0 and len(ptri) > 1:
                dec = vtk.vtkQuadricDecimation()
                dec.SetInputData(make_polydata(ppts, ptri))
                dec.SetTargetReduction(reduction)
                dec.Update()
                if dec.GetOutput().GetNumberOfCells() > 0:
                    ppts, ptri = polydata_arrays(dec.GetOutput())
                else:
                    ppts, ptri = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
            pts_list.append(ppts)
            tri_list.append(ptri + offset)
            lab_list.append(np.repeat(pair[idx[:1]], len(ptri), axis=0))
            offset += len(ppts)
        all_pts = np.vstack(pts_list)
        all_tri = np.vstack(tri_list)
        out_labels = np.vstack(lab_list)
        out_points, inverse = np.unique(all_pts, axis=0, return_inverse=True)
        out_tri = inverse.reshape(-1)[all_tri]
        stats["label_pairs"] = int(len(keys))
    degenerate = (out_tri[:, 0] == out_tri[:, 1]) | (out_tri[:, 1] == out_tri[:, 2]) | (out_tri[:, 0] == out_tri[:, 2])
    out_tri, out_labels = out_tri[~degenerate], out_labels[~degenerate]
    stats["degenerate_dropped"] = int(degenerate.sum())
    stats["decimate_seconds"] = time.perf_counter() - t
    stats["seconds"] = time.perf_counter() - t_all
    stats["target"] = int(target)
    stats["output_triangles"] = int(len(out_tri))
    stats["output_vertices"] = int(len(out_points))

    write_ply(args.output, out_points, out_tri, out_labels)
    text = json.dumps(stats)
    print(text)
    if args.stats_json:
        with open(args.stats_json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
