#!/usr/bin/python3
"""Randomized end-to-end check of grainmesh's guarantees.

Each case draws a small synthetic volume (shape, size down to 2 voxels on an
axis, grain count, kept slices, voxel spacing, origin, a void ball, large
sparse region ids, speckle noise or a checkerboard), then
  - extracts, verifies, simplifies in memory and verifies again;
  - runs `grainmesh run` and three of: by blocks, tiled facet stage, one
    thread, no per-facet pass, no smoothing, interrupted then --resume, two
    MPI ranks, VDB input;
and checks every surface verifies (0 voxels on the wrong side, 0 intersecting
triangles: a run's own verification, then `grainmesh verify` of each of its written
surface.ply, .drc and .dream3d against its work/volume.h5) and that the runs promised to be
identical (tiled, one thread, resumed, MPI, VDB) give the plain run's
surface.ply and surface.drc byte for byte. A case's seed fixes everything, so a failure is reproduced with
`--first SEED --cases 1`.

Usage: scripts/stress.py [--cases N] [--first SEED] [--binary PATH] [--work DIR]
Needs python3-h5py and python3-numpy (`scripts/setup.sh --bench`); MPI cases
need mpirun (openmpi-bin). Exit code 1 when any case failed.
"""
import argparse
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SPACINGS = ["1,1,1", "0.4,0.4,0.12", "0.3,0.7,0.11", "2.5,2.5,7", "0.001,0.001,0.003", "1000,1000,1300",
            "0.1,0.2,0.3"]
ORIGINS = [None, None, (0.37, -12.9, 3.3), (1000.1, 2000.7, -499.7)]
SHAPES = ["voronoi", "voronoi", "voronoi", "sphere-boxes", "spiral", "sphere"]
# name, extra [simplify] lines, kind: verify (must verify), same (must equal the plain run), resume, mpi, vdb.
MODES = [("blocks", "block_voxels = 8\n", "verify"), ("tiled", "facet_tile_voxels = 6\n", "same"),
         ("serial", "[resources]\nthreads = 1\n", "same"), ("nofacet", "per_facet = false\n", "verify"),
         ("nosmooth", "smoothing = false\n", "verify"), ("resume", "", "resume"), ("mpi", "", "mpi"),
         ("vdb", "", "vdb")]


def run(*command):
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True)
    return result.returncode, (result.stdout + result.stderr)[-500:]


def edit_labels(files, edit):
    for path in files:
        with h5py.File(path, "r+") as h5:
            edit(h5)


def check_case(seed, binary, work):
    """Returns (description, list of failures)."""
    rnd = random.Random(seed)
    thin = rnd.random() < 0.25
    low = 2 if thin else 6
    dims = (rnd.randint(low, 34), rnd.randint(low, 34), rnd.randint(2 if thin else 5, 22))
    grains = rnd.randint(2, 70)
    shape = rnd.choice(SHAPES)
    void = rnd.random() < 0.3
    keep = rnd.choice([0, 2, 3, 4, 7])
    if keep >= dims[2]:
        keep = 0
    spacing = rnd.choice(SPACINGS)
    origin = rnd.choice(ORIGINS)
    # Sparse, large region ids (as a segmentation's own ids often are), up to
    # near the int32 limit.
    relabel = rnd.random() < 0.3
    size = "x".join(map(str, dims))
    desc = (f"seed {seed}: {shape} {size}, {grains} grains, keep every {keep or 1}, spacing {spacing}, "
            f"origin {origin}, void blob {void}, large ids {relabel}")
    failures = []
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    synth = [binary, "-q", "synth", shape, "--size", size, "--grains", grains, "--seed", seed, "--spacing", spacing,
             "-o", work / "in.h5"] + (["--keep-every", keep] if keep else [])
    code, out = run(*synth)
    if code:
        return desc, [("synth", out)]
    files = [work / "in.h5"] + ([work / "in.sparse.h5"] if keep else [])
    source = files[-1]
    if void:
        # Background outside the sample: a ball of void (-1) in every file.
        centre = (rnd.randint(0, dims[0]), rnd.randint(0, dims[1]), rnd.randint(0, dims[2]))
        radius = rnd.randint(2, 8)

        def add_void(h5):
            labels = h5["labels"][...]
            z, y, x = np.ogrid[:labels.shape[0], :labels.shape[1], :labels.shape[2]]
            ball = (x - centre[0]) ** 2 + (y - centre[1]) ** 2 + (z - centre[2]) ** 2 <= radius * radius
            labels[ball & (labels != -2)] = -1
            h5["labels"][...] = labels
        edit_labels(files, add_void)
    # Adversarial labels, drawn apart so that the other draws of a seed stay
    # as they were: isolated one-voxel grains and flipped voxels (EBSD's
    # misindexed points), or a checkerboard, where every cube is mixed and
    # triple lines and quad points are everywhere.
    noise_rnd = random.Random(f"noise-{seed}")
    noise = noise_rnd.choice([None, None, None, "speckle", "speckle", "checker"])
    if noise:
        fraction = noise_rnd.choice([0.01, 0.05, 0.2, 0.5])
        cell = noise_rnd.choice([1, 1, 2])
        kinds = noise_rnd.randint(2, 4)
        desc += f", {noise}" + (f" {fraction}" if noise == "speckle" else f" cell {cell}, {kinds} labels")

        def add_noise(h5):
            labels = h5["labels"][...].astype(np.int64)
            known = labels >= 0
            rng = np.random.default_rng(seed)
            if noise == "speckle":
                flip = rng.random(labels.shape) < fraction
                present = np.unique(labels[known])
                fresh = rng.random(labels.shape) < 0.5
                new_ids = labels.max() + 1 + np.arange(labels.size).reshape(labels.shape)
                drawn = present[rng.integers(0, len(present), labels.shape)] if len(present) else new_ids
                labels = np.where(flip & known, np.where(fresh, new_ids, drawn), labels)
            else:
                z, y, x = np.indices(labels.shape)
                labels = np.where(known, (x // cell + y // cell + z // cell) % kinds + 1, labels)
            h5["labels"][...] = labels.astype(np.int32)
        edit_labels(files, add_noise)
    if relabel:
        def spread_ids(h5):
            labels = h5["labels"][...].astype(np.int64)
            region = labels >= 0
            # Spread over the whole int32 range: Draco's coder once failed
            # only for ids near 2^31 (2147483647 included).
            labels[region] = (labels[region] * 30246233 + 7) % 2147483000 + 647
            h5["labels"][...] = labels.astype(np.int32)
        edit_labels(files, spread_ids)
    if origin:
        edit_labels(files, lambda h5: h5["labels"].attrs.__setitem__(
            "origin", np.array([origin[2], origin[1], origin[0]], dtype="f8")))
    with h5py.File(source, "r") as h5:
        all_void = not (h5["labels"][...] >= 0).any()
    if all_void:
        desc += ", all void"
    # In memory: extract, simplify, verify both.
    volume = source
    if keep:
        code, out = run(binary, "-q", "interpolate", source, "-o", work / "i.h5")
        if code:
            return desc, [("interpolate", out)]
        volume = work / "i.h5"
    for step in (["extract", volume, "-o", work / "m.ply"], ["verify", volume, work / "m.ply"],
                 ["simplify", volume, work / "m.ply", "-o", work / "s.ply"], ["verify", volume, work / "s.ply"]):
        code, out = run(binary, "-q", *step)
        if code:
            failures.append((" ".join(map(str, step[:1] + step[-1:])), f"exit {code} {out}"))
            break
    # Runs.
    for name, extra, kind in [("run", "", "verify")] + rnd.sample(MODES, 3):
        config = work / f"{name}.toml"
        path = work / "in.vdb" if kind == "vdb" else source
        if kind == "vdb":
            code, out = run(binary, "-q", "ingest", source, "-o", path)
            if code:
                failures.append(("ingest vdb", out))
                continue
        config.write_text(f'version = 1\n[input]\npath = "{path}"\n[output]\nfolder = "{work / name}"\n'
                          f"[simplify]\nchunk_layers = 3\n{extra}")
        command = [binary, "--no-progress", "-q", "run", config]
        if kind == "resume":
            code, out = run(*command, "--max-time", "0.2")
            if code not in (0, 5):
                failures.append((f"{name} (interrupted)", f"exit {code} {out}"))
                continue
            command.append("--resume")
        if kind == "mpi":
            if not shutil.which("mpirun"):
                continue
            command = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", "2", "--bind-to", "none",
                       *command, "--set", "resources.threads=1"]
        code, out = run(*command)
        if all_void:
            # Nothing to mesh: the run must say so as an input error (exit 3).
            if code != 3 or "every voxel is void" not in out:
                failures.append((name, f"all-void volume: exit {code}, expected 3 {out}"))
            continue
        if code:
            meaning = " (the run's verification failed)" if code == 6 else ""
            failures.append((name, f"exit {code}{meaning} {out}"))
            continue
        # The delivered file, judged from outside against the volume the run
        # made it from (work/volume.h5: the interpolated or ingested labels).
        # Every delivered file: the .drc is quantised on the run's grid and the
        # .dream3d holds float32, each must separate the voxels as the PLY does.
        for output in ("surface.ply", "surface.drc", "surface.dream3d"):
            if not (work / name / output).exists():
                continue
            code, out = run(binary, "-q", "verify", work / name / "work" / "volume.h5", work / name / output)
            if code:
                failures.append((f"{name}: verify {output}", f"exit {code} {out}"))
        if kind != "verify":
            for output in ("surface.ply", "surface.drc"):
                plain = work / "run" / output
                if plain.exists() and plain.read_bytes() != (work / name / output).read_bytes():
                    failures.append((f"{name}: {output} differs from the plain run's", ""))
    return desc, failures


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=20)
    parser.add_argument("--first", type=int, default=1, help="seed of the first case")
    parser.add_argument("--binary", default=str(ROOT / "build" / "src" / "grainmesh"))
    parser.add_argument("--work", default="/tmp/grainmesh-stress")
    args = parser.parse_args()
    failed = 0
    for seed in range(args.first, args.first + args.cases):
        desc, failures = check_case(seed, args.binary, Path(args.work))
        print(f"{'FAIL' if failures else 'ok  '} {desc}", flush=True)
        for what, out in failures:
            print(f"     {what}: {out.strip()}", flush=True)
        failed += bool(failures)
    print(f"{args.cases - failed} of {args.cases} cases passed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
