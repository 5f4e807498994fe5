#!/usr/bin/python3
"""grainmesh benchmark suite (issue 7): runs every case, writes one JSON result
per case into bench/results/, then regenerates docs/benchmarks.md and the plots
(scripts/bench/report.py).

Usage: scripts/bench.sh [--quick] [--only CASE ...]   (the wrapper builds first)
       /usr/bin/python3 scripts/bench/bench.py [--quick] [--only CASE ...] [--list]

Every case records the machine (cores, CPU model, memory), date, git commit,
load average, each command line, and per command wall time (median of the
repeats), user CPU time and the process's own peak RSS (os.wait4).
Standard library only; the plots need Debian's python3-matplotlib.
"""
import argparse
import datetime
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = Path(os.environ.get("SHARED_DATA", ROOT.parent / "shared" / "data"))
GB = 1 << 30


class Bench:
    def __init__(self, args):
        self.quick = args.quick
        self.binary = Path(args.binary).resolve()
        self.work = Path(args.work)
        self.results = Path(args.results)
        self.work.mkdir(parents=True, exist_ok=True)
        self.results.mkdir(parents=True, exist_ok=True)
        self.repeats = args.repeats
        self.threads = args.threads
        self.resume = getattr(args, "resume", False)
        self.max_time = getattr(args, "max_time", None)

    # ---- running commands -------------------------------------------------
    def measure(self, argv, log_name, check=True):
        """Runs argv once; returns wall s, user+sys CPU s and the peak RSS of
        that process (bytes). Output goes to WORK/logs/LOG_NAME.log."""
        logs = self.work / "logs"
        logs.mkdir(exist_ok=True)
        log_path = logs / f"{log_name}.log"
        start = time.monotonic()
        with open(log_path, "w") as log:
            process = subprocess.Popen([str(a) for a in argv], stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
            _, status, usage = os.wait4(process.pid, 0)
        wall = time.monotonic() - start
        code = os.waitstatus_to_exitcode(status)
        if check and code != 0:
            tail = log_path.read_text(errors="replace")[-3000:]
            raise RuntimeError(f"command failed (exit {code}): {' '.join(map(str, argv))}\n{tail}")
        return {"wall_seconds": wall, "cpu_seconds": usage.ru_utime + usage.ru_stime,
                "peak_rss_bytes": usage.ru_maxrss * 1024, "exit_code": code}

    def timed(self, argv, log_name, repeats=1, check=True):
        """Runs argv `repeats` times; medians of wall and CPU, max of peak RSS."""
        runs = [self.measure(argv, f"{log_name}.{i}" if repeats > 1 else log_name, check) for i in range(repeats)]
        return {"command": " ".join(self.show(a) for a in argv), "runs": len(runs),
                "wall_seconds": statistics.median(r["wall_seconds"] for r in runs),
                "wall_seconds_all": [round(r["wall_seconds"], 3) for r in runs],
                "cpu_seconds": statistics.median(r["cpu_seconds"] for r in runs),
                "peak_rss_bytes": max(r["peak_rss_bytes"] for r in runs),
                "exit_code": runs[-1]["exit_code"]}

    def show(self, arg):
        text = str(arg)
        return text.replace(str(self.work), "$BENCH_DIR").replace(str(self.binary), "grainmesh").replace(
            str(ROOT) + "/", "")

    def gm(self, *args):
        return [self.binary, "--no-progress", *args]

    def synth(self, name, shape, *args, keep_every=None):
        """Ground truth WORK/NAME.h5 (and NAME.sparse.h5); cached across runs."""
        truth = self.work / f"{name}.h5"
        sparse = self.work / f"{name}.sparse.h5"
        if not truth.exists() or (keep_every and not sparse.exists()):
            extra = ["--keep-every", str(keep_every)] if keep_every else []
            self.measure(self.gm("-q", "synth", shape, *args, *extra, "-o", truth), f"synth-{name}")
        return truth, sparse

    @staticmethod
    def load(path):
        with open(path) as stream:
            return json.load(stream)

    # ---- stage helpers ------------------------------------------------------
    def extract(self, name, volume, repeats):
        mesh = self.work / f"{name}.ply"
        report = self.work / f"{name}.extract.json"
        timing = self.timed(self.gm("extract", volume, "-o", mesh, "--report-json", report), f"extract-{name}", repeats)
        return mesh, {"timing": timing, "report": self.load(report)}

    def simplify(self, name, volume, mesh, repeats, extra=()):
        out = self.work / f"{name}.s.ply"
        report = self.work / f"{name}.simplify.json"
        timing = self.timed(self.gm("simplify", volume, mesh, "-o", out, "--report-json", report, *extra),
                            f"simplify-{name}", repeats)
        return out, {"timing": timing, "report": self.load(report)}

    def verify(self, name, volume, mesh, reference=None):
        report = self.work / f"{name}.verify.json"
        extra = ["--reference", reference] if reference else []
        timing = self.timed(self.gm("verify", volume, mesh, "--json", report, *extra), f"verify-{name}", check=False)
        data = self.load(report)
        summary = {"passed": data.get("passed"),
                   "violations": data.get("separation", {}).get("violations"),
                   "checked_voxels": data.get("separation", {}).get("checked_voxels"),
                   "intersecting_pairs": data.get("intersections", {}).get("intersecting_pairs")}
        hausdorff = data.get("hausdorff")
        if isinstance(hausdorff, dict):
            summary["hausdorff"] = hausdorff
        return {"timing": timing, "summary": summary}

    def interpolate(self, name, sparse, method_args, score_args, repeats=1):
        out = self.work / f"{name}.i.h5"
        report = self.work / f"{name}.interpolate.json"
        argv = self.gm("-q", "interpolate", sparse, "-o", out, "--threads", str(self.threads), *score_args,
                       *method_args, "--report-json", report)
        timing = self.timed(argv, f"interpolate-{name}", repeats)
        return out, {"timing": timing, "report": self.load(report)}


# ---- cases ------------------------------------------------------------------
def case_sphere(b):
    """Paper Fig. 7: a ball in a 32^3 volume."""
    return surface_case(b, "sphere", ["synth", "sphere", "--no-optical"], paper={"midpoint_inner": 8912,
                                                                                  "simplified_inner": 242})


def case_sphere_boxes(b):
    """Paper Fig. 8 and Table 1: a ball over two boxes, 64^3."""
    return surface_case(b, "sphere_boxes", ["synth", "sphere-boxes", "--no-optical"],
                        paper={"midpoint_inner": 133534, "simplified_inner": 986, "extract_seconds": 40,
                               "simplify_seconds": 3})


def surface_case(b, name, synth_args, paper):
    volume = b.work / f"{name}.h5"
    if not volume.exists():
        b.measure(b.gm("-q", *synth_args, "-o", volume), f"synth-{name}")
    mesh, extract = b.extract(name, volume, b.repeats)
    simplified, simplify = b.simplify(name, volume, mesh, b.repeats)
    return {"paper": paper, "extract": extract, "simplify": simplify,
            "verify_midpoint": b.verify(f"{name}.mid", volume, mesh),
            "verify_simplified": b.verify(f"{name}.simplified", volume, simplified)}


INTERPOLATION_METHODS = [
    ("nearest", ["--method", "nearest"]),
    ("distance", ["--method", "distance"]),
    ("potts_no_grey", ["--optical", "none"]),
    ("potts_grey", None),  # per dataset: which grey image mode
]


def interpolation_ladder(b, name, sparse, score_args, grey_args, time_repeats=1):
    rows = {}
    for method, args in INTERPOLATION_METHODS:
        repeats = time_repeats if method == "potts_grey" else 1
        _, result = b.interpolate(f"{name}-{method}", sparse, args if args is not None else grey_args, score_args,
                                  repeats)
        rows[method] = {"score": result["report"].get("score"), "timing": result["timing"],
                        "seconds": result["report"].get("seconds"),
                        "updates_per_second": result["report"].get("updates_per_second")}
    return rows


def case_spiral(b):
    """Paper Fig. 4 and Table 1 (BI 90 s): a five-region spiral, every 5th slice."""
    truth, sparse = b.synth("spiral", "spiral", "--seed", "7", keep_every=5)
    whole = interpolation_ladder(b, "spiral", sparse, ["--truth", truth], ["--optical", "positive"],
                                 time_repeats=b.repeats)
    outer = interpolation_ladder(b, "spiral-outer", sparse, ["--truth", truth, "--score-min-radius", "40"],
                                 ["--optical", "positive"])
    return {"paper": {"interpolate_seconds": 90}, "whole": whole, "outer_arms": outer}


def voronoi_size(b):
    # The paper's tantalum size; --quick uses an eighth of it (same grain size).
    return ("100x106x71", 1180) if b.quick else ("800x213x71", 19000)


def synth_voronoi(b, size, grains):
    """The tantalum-like Voronoi at `size`, cached under a name with the size
    (the quick and full suites share the work folder)."""
    return b.synth(f"voronoi-{size}", "voronoi", "--size", size, "--grains", str(grains), "--seed", "7",
                   keep_every=5)


def case_voronoi(b):
    """Paper Table 1 tantalum row: 800x213x71, 19,000 grains, every 5th slice."""
    size, grains = voronoi_size(b)
    truth, sparse = synth_voronoi(b, size, grains)
    ladder = interpolation_ladder(b, "voronoi", sparse, ["--truth", truth], ["--optical", "positive"])
    interpolated = b.work / "voronoi-potts_grey.i.h5"
    mesh, extract = b.extract("voronoi", interpolated, 1)
    simplified, simplify = b.simplify("voronoi", interpolated, mesh, 1)
    return {"size": size, "grains": grains,
            "paper": {"interpolate_seconds": 600, "extract_seconds": 3900, "simplify_seconds": 720,
                      "midpoint_triangles": 23754424, "simplified_triangles": 2303982, "grains": 19037},
            "interpolation": ladder, "extract": extract, "simplify": simplify,
            "verify_simplified": b.verify("voronoi.simplified", interpolated, simplified)}


def run_config(b, name, input_path, memory_limit, extra_sets=(), extra_args=(), launcher=(), resumable=False):
    """`grainmesh run` in a fresh WORK/run-NAME; `launcher` goes before the
    binary (mpirun ...), `extra_args` after the config (--stop-after ...).
    `resumable` (the opt-in cases that take hours): the run gets `--resume`
    and bench's `--max-time`, and each process's timing is appended to
    WORK/run-NAME.processes.json; with bench's `--resume` the folder is kept,
    so an interrupted run continues, and the timing is the processes' sum
    (wall, CPU) and largest peak RSS."""
    folder = b.work / f"run-{name}"
    processes_path = b.work / f"run-{name}.processes.json"
    continuing = resumable and b.resume and folder.exists()
    if not continuing:
        if folder.exists():
            shutil.rmtree(folder)
        processes_path.unlink(missing_ok=True)
    config = b.work / f"run-{name}.toml"
    config.write_text(f'version = 1\n[input]\npath = "{input_path}"\n[output]\nfolder = "{folder}"\n'
                      f'[resources]\nmemory_limit = "{memory_limit}"\n')
    sets = []
    for item in extra_sets:
        sets += ["--set", item]
    if resumable:
        extra_args = [*extra_args, "--resume"]
        if b.max_time:
            extra_args += ["--max-time", str(b.max_time)]
    processes = b.load(processes_path) if continuing and processes_path.exists() else []
    log_name = f"run-{name}" + (f".{len(processes)}" if processes else "")
    timing = b.timed([*launcher, *b.gm("run", config, *extra_args, *sets)], log_name, check=False)
    if resumable:
        processes.append(timing)
        processes_path.write_text(json.dumps(processes, indent=2) + "\n")
        timing = {**timing, "wall_seconds": sum(p["wall_seconds"] for p in processes),
                  "cpu_seconds": sum(p["cpu_seconds"] for p in processes),
                  "peak_rss_bytes": max(p["peak_rss_bytes"] for p in processes)}
    report_path = folder / "report.json"
    report = b.load(report_path) if report_path.exists() else None
    if resumable and report and timing["exit_code"] != 0:
        report = None  # an earlier process's; this one stopped before writing its own
    result = {"timing": timing, "memory_limit": memory_limit, "report": report}
    if resumable:
        result["processes"] = processes
        result["interrupted"] = timing["exit_code"] == 5
    if timing["exit_code"] != 0:
        # The run's own error message (the log's last error line).
        errors = [line for line in (b.work / "logs" / f"{log_name}.log").read_text(errors="replace").splitlines()
                  if line.startswith("[E]")]
        result["error"] = errors[-1][4:] if errors else None
    return folder, result


def file_sizes(b, folder, name):
    """Draco vs PLY vs gzip'd PLY of one run's surface."""
    ply = folder / "surface.ply"
    drc = folder / "surface.drc"
    if not ply.exists():
        return None
    gz = b.work / f"{name}.surface.ply.gz"
    with open(gz, "wb") as out:
        subprocess.run(["gzip", "-9", "-c", str(ply)], stdout=out, check=True)
    sizes = {"ply_bytes": ply.stat().st_size, "ply_gzip9_bytes": gz.stat().st_size}
    if drc.exists():
        sizes["draco_bytes"] = drc.stat().st_size
    return sizes


def case_run(b):
    """Issue 6: the whole `grainmesh run` with a memory limit (the tantalum size,
    every 5th slice, grey guide), and the output sizes."""
    size, grains = voronoi_size(b)
    _, sparse = synth_voronoi(b, size, grains)
    folder, run = run_config(b, "voronoi", sparse, "1GiB")
    run["size"] = size
    run["grains"] = grains
    run["paper"] = {"seconds": 87 * 60, "max_triangles_in_memory": 8149974}
    run["sizes"] = file_sizes(b, folder, "voronoi")
    return run


def case_run_large(b):
    """Issue 6: `grainmesh run` on a 1024x1024x256 Voronoi of 60,000 grains
    (dense labels 1 GiB; every 5th slice, grey guide) with a 2 GiB limit."""
    size, grains = "1024x1024x256", 60000
    _, sparse = synth_voronoi(b, size, grains)
    folder, run = run_config(b, "large", sparse, "2GiB", resumable=True)
    run["size"] = size
    run["grains"] = grains
    stages = (run["report"] or {}).get("stages", {})
    if "skipped" in stages.get("verify", {}):
        # Verified outside the budget when the run's own check did not fit.
        report = b.work / "run-large.verify.json"
        timing = b.timed(b.gm("verify", folder / "interpolated.h5", folder / "surface.ply", "--json", report),
                         "verify-large", check=False)
        run["separate_verify"] = {"timing": timing, "report": b.load(report) if report.exists() else None}
    return run


def case_cluster(b):
    """Issue 8: MPI hand-out of gaps and facet units, 1 rank vs 2 ranks.
    The tantalum size (every 5th slice, as `run`), 1 rank x all threads vs
    mpirun -np 2 x 1 thread, both stopped after the facet stage; the per-unit
    costs come from the work manifests. Both modes use the --quick size: at
    the tantalum size the two runs alone took 41 minutes (session 4, in
    docs/benchmark_log.md), too long for the full suite's hour."""
    b_quick = argparse.Namespace(quick=True)
    size, grains = voronoi_size(b_quick)
    _, sparse = synth_voronoi(b, size, grains)
    memory_limit = "8GiB"
    stop = ["--stop-after", "facets"]

    def manifest_details(folder):
        path = folder / "work" / "manifest.json"
        units = b.load(path).get("units", {}) if path.exists() else {}
        return {"volume": units.get("volume"), "facets": units.get("facets")}

    folder, one = run_config(b, "cluster-1rank", sparse, memory_limit, extra_args=stop)
    one.update({"ranks": 1, "threads_per_rank": os.cpu_count(), "manifest": manifest_details(folder)})
    one.pop("report", None)  # --stop-after facets writes none
    result = {"size": size, "grains": grains, "memory_limit": memory_limit, "one_rank": one}
    mpirun = shutil.which("mpirun")
    if not mpirun:
        result["two_ranks"] = {"skipped": "mpirun not found (Debian: openmpi-bin)"}
        return result
    launcher = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", "2", "--bind-to", "none"]
    folder, two = run_config(b, "cluster-2ranks", sparse, memory_limit, extra_sets=["resources.threads=1"],
                             extra_args=stop, launcher=launcher)
    two.update({"ranks": 2, "threads_per_rank": 1, "manifest": manifest_details(folder)})
    two.pop("report", None)
    # os.wait4 on mpirun: CPU summed over the ranks, peak RSS the largest single process.
    two["timing"]["rss_note"] = "largest single process (a rank)"
    result["two_ranks"] = two
    return result


def case_real(b):
    """The real sections of ../shared/data with every 2nd/3rd/5th slice kept:
    interpolation accuracy, then the whole pipeline on the Potts result."""
    datasets = [("ferrite_ebsd", "ferrite_ebsd.h5"), ("brain_tissue_mri", "brain_tissue_mri.h5")]
    present = [(name, SHARED_DATA / file) for name, file in datasets if (SHARED_DATA / file).exists()]
    if not present:
        return {"skipped": f"no real data in {SHARED_DATA}"}
    result = {}
    for name, path in present:
        entry = {"file": str(path.name), "keep_every": {}}
        for keep in (2, 3, 5):
            entry["keep_every"][str(keep)] = interpolation_ladder(b, f"{name}-k{keep}", path,
                                                                   ["--keep-every", str(keep)],
                                                                   ["--optical", "gradient"])
        interpolated = b.work / f"{name}-k5-potts_grey.i.h5"
        folder, run = run_config(b, name, interpolated, "2GiB")
        run["sizes"] = file_sizes(b, folder, name)
        entry["pipeline_keep_every_5"] = run
        result[name] = entry
    return result


def case_scaling(b):
    """Times and peak memory of each stage for Voronoi volumes of 1x, 4x, 16x the
    voxels (grains in proportion: one per 637 voxels, as in the tantalum case)."""
    sizes = [(64, 64, 40), (128, 128, 40), (256, 256, 40)] if not b.quick else [(48, 48, 20), (96, 96, 20)]
    rows = []
    for factor_index, (nx, ny, nz) in enumerate(sizes):
        voxels = nx * ny * nz
        grains = max(4, round(voxels / 637))
        name = f"scale{factor_index}"
        truth, sparse = b.synth(name, "voronoi", "--size", f"{nx}x{ny}x{nz}", "--grains", str(grains), "--seed",
                                "11", keep_every=5)
        interpolated, interp = b.interpolate(name, sparse, [], [])
        mesh, extract = b.extract(name, interpolated, 1)
        simplified, simplify = b.simplify(name, interpolated, mesh, 1)
        verify = b.verify(f"{name}.simplified", interpolated, simplified)
        rows.append({"size": f"{nx}x{ny}x{nz}", "voxels": voxels, "grains": grains, "interpolate": interp,
                     "extract": extract, "simplify": simplify, "verify_simplified": verify})
    return {"rows": rows}


def case_peers(b):
    """Peers on the same midpoint surfaces: meshoptimizer per facet with locked
    borders and VTK's discrete marching cubes + windowed sinc + quadric
    decimation, at grainmesh's triangle count and at the count meshoptimizer
    reaches with a 1% error bound; all judged by `grainmesh verify`."""
    meshopt = b.binary.parent.parent / "scripts" / "peers" / "grainmesh_peer_meshopt"
    vtk = ROOT / "scripts" / "peers" / "vtk_peer.py"
    have_vtk = vtk.exists() and subprocess.run(["/usr/bin/python3", "-c", "import vtk, h5py"],
                                               capture_output=True).returncode == 0
    rows = {}
    volumes = [("sphere", "sphere", []), ("sphere_boxes", "sphere-boxes", [])]
    if not b.quick:  # --quick: the figures' volumes only
        volumes.append(("voronoi_100x100x40", "voronoi", ["--size", "100x100x40", "--grains", "375", "--seed", "5"]))
    for name, shape, extra in volumes:
        volume = b.work / f"peer-{name}.h5"
        if not volume.exists():
            b.measure(b.gm("-q", "synth", shape, "--no-optical", *extra, "-o", volume), f"synth-peer-{name}")
        mesh, _ = b.extract(f"peer-{name}", volume, 1)
        methods = []

        def judge(label, out, seconds, triangles, timing):
            verify = b.verify(f"peer-{name}.{len(methods)}", volume, out, reference=mesh) if out.exists() else None
            methods.append({"method": label, "seconds": seconds, "triangles": triangles, "timing": timing,
                            "verify": verify["summary"] if verify else None,
                            "verify_report": b.load(b.work / f"peer-{name}.{len(methods)}.verify.json")
                            if verify else None})

        def ours(label, target):
            out, result = b.simplify(f"peer-{name}-{target}", volume, mesh, 1,
                                     extra=["--target", str(target)] if target else [])
            judge(label, out, result["report"]["seconds"], result["report"]["output_triangles"], result["timing"])
            return result["report"]["output_triangles"]

        def peer(label, tool, argv, stats):
            timing = b.timed(argv, f"{tool}-{name}-{len(methods)}", check=False)
            report = b.load(stats) if stats.exists() else {}
            out = Path(argv[argv.index("-o") + 1])
            judge(label, out, report.get("seconds"), report.get("output_triangles"), timing)
            return report.get("output_triangles")

        count = ours("grainmesh simplify", 0)
        loose = None
        if meshopt.exists():
            out = b.work / f"peer-{name}.meshopt.ply"
            stats = b.work / f"peer-{name}.meshopt.json"
            peer(f"Laplacian x10 + meshopt per facet @ {count}", "meshopt",
                 [meshopt, mesh, "-o", out, "--target-triangles", str(count), "--stats-json", stats], stats)
            out = b.work / f"peer-{name}.meshopt1.ply"
            stats = b.work / f"peer-{name}.meshopt1.json"
            loose = peer("Laplacian x10 + meshopt per facet, error 1%", "meshopt",
                         [meshopt, mesh, "-o", out, "--ratio", "1e-9", "--target-error", "0.01", "--stats-json",
                          stats], stats)
        if have_vtk:
            for target in [count] + ([loose] if loose else []):
                out = b.work / f"peer-{name}.vtk{target}.ply"
                stats = b.work / f"peer-{name}.vtk{target}.json"
                peer(f"VTK discrete MC + windowed sinc + quadric decimation @ {target}", "vtk",
                     ["/usr/bin/python3", vtk, volume, "-o", out, "--target-triangles", str(target), "--stats-json",
                      stats], stats)
        if loose:
            ours(f"grainmesh simplify --target {loose}", loose)
        rows[name] = {"midpoint_triangles": b.load(b.work / f"peer-{name}.extract.json")["triangles"],
                      "meshopt_built": meshopt.exists(), "vtk_available": have_vtk, "methods": methods}
    return rows


def case_interpolate_memory(b):
    """Issue 3: interpolation streams gap by gap, so a 10x taller stack (10x the
    grains) must not need much more memory."""
    base, grains = voronoi_size(b)
    nx, ny, nz = (int(v) for v in base.split("x"))
    tall = f"{nx}x{ny}x{(nz - 1) * 10 + 1}"
    rows = []
    for name, size, count in (("voronoi", base, grains), ("tall", tall, grains * 10)):
        _, sparse = (synth_voronoi(b, size, count) if name == "voronoi" else
                     b.synth(f"tall-{size}", "voronoi", "--size", size, "--grains", str(count), "--seed", "7",
                             keep_every=5))
        _, result = b.interpolate(f"memory-{name}", sparse, [], [])
        rows.append({"size": size, "grains": count, "timing": result["timing"],
                     "peak_memory_bytes": result["report"].get("peak_memory_bytes")})
    return {"rows": rows}


def case_verifier(b):
    """Issue 4: the verifier on every voxel of a 256^3 Voronoi's midpoint surface
    (--quick: 128^3)."""
    n, grains = (128, 125) if b.quick else (256, 1000)
    name = f"verifier{n}"
    volume = b.work / f"{name}.h5"
    if not volume.exists():
        b.measure(b.gm("-q", "synth", "voronoi", "--size", f"{n}x{n}x{n}", "--grains", str(grains), "--no-optical",
                       "--seed", "3", "-o", volume), f"synth-{name}")
    mesh, extract = b.extract(name, volume, 1)
    verify = b.verify(f"{name}.mid", volume, mesh)
    return {"size": f"{n}^3", "grains": grains, "extract": extract, "verify": verify}


CASES = {
    "sphere": case_sphere,
    "sphere_boxes": case_sphere_boxes,
    "spiral": case_spiral,
    "voronoi": case_voronoi,
    "run": case_run,
    "run_large": case_run_large,
    "cluster": case_cluster,
    "real": case_real,
    "peers": case_peers,
    "scaling": case_scaling,
    "verifier": case_verifier,
    "interpolate_memory": case_interpolate_memory,
}

# Cases only run when named with --only: they take hours (the suite's budget
# is an hour).
OPT_IN = {"run_large"}


def machine():
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = 0
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                memory = int(line.split()[1]) * 1024
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu_model": model, "memory_bytes": memory}


def git_commit():
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                check=True).stdout.strip()
        # The suite's own outputs (results, the generated page and plots) do
        # not make the measured code "local changes".
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":!bench/results", ":!docs/benchmarks.md", ":!docs/img"], cwd=ROOT,
                               capture_output=True, text=True).stdout.strip()
        return commit + ("+local changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def write_record(path, record):
    """Atomically: a stopped suite leaves the previous record, never half of one."""
    temporary = path.with_suffix(".json.tmp")
    temporary.write_text(json.dumps(record, indent=2) + "\n")
    temporary.replace(path)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the subset that finishes in a few minutes")
    parser.add_argument("--only", nargs="+", choices=sorted(CASES), help="run only these cases")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--binary", default=str(ROOT / "build" / "src" / "grainmesh"))
    parser.add_argument("--work", default=os.environ.get("BENCH_DIR", "/tmp/grainmesh-bench"))
    parser.add_argument("--results", default=str(ROOT / "bench" / "results"))
    parser.add_argument("--repeats", type=int, default=3, help="runs per timed small case (median)")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--no-report", action="store_true", help="do not regenerate docs/benchmarks.md")
    parser.add_argument("--resume", action="store_true",
                        help="opt-in cases: continue the interrupted run in WORK instead of starting afresh")
    parser.add_argument("--max-time", type=float, help="opt-in cases: the run stops (resumably) after this many s")
    args = parser.parse_args()
    if args.list:
        for name, function in CASES.items():
            note = " (only with --only)" if name in OPT_IN else ""
            print(f"{name:18s} {function.__doc__.splitlines()[0]}{note}")
        return 0
    bench = Bench(args)
    if not bench.binary.exists():
        print(f"bench: {bench.binary} not found (run scripts/bench.sh, which builds first)", file=sys.stderr)
        return 1
    # --quick: the figures' small cases, the interpolation and run cases at a
    # quarter of the tantalum size, two scaling steps.
    names = args.only or [name for name in CASES if name not in OPT_IN]
    failures = 0
    suite_started = time.monotonic()
    suite_record = {"case": "suite_quick" if args.quick else "suite", "quick": args.quick, "machine": machine(),
                    "commit": git_commit(),
                    "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                    "load_average_before": list(os.getloadavg()), "threads": args.threads}
    case_seconds = {}
    for name in names:
        started = time.monotonic()
        print(f"bench: {name} ...", flush=True)
        record = {"case": name, "quick": args.quick, "machine": machine(), "commit": git_commit(),
                  "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                  "load_average_before": list(os.getloadavg()), "threads": args.threads}
        try:
            record["result"] = CASES[name](bench)
        except Exception as error:  # recorded, reported, and the suite goes on
            record["error"] = str(error)
            failures += 1
            print(f"bench: {name} FAILED: {error}", file=sys.stderr)
        record["seconds"] = time.monotonic() - started
        suffix = "-quick" if args.quick else ""
        path = bench.results / f"{name}{suffix}.json"
        write_record(path, record)
        print(f"bench: {name} done in {record['seconds']:.1f} s -> {path}", flush=True)
        case_seconds[name] = record["seconds"]
    if not args.only:
        # The whole suite's own time (issue 7: quick under 10 minutes, full
        # under an hour), setup and build excluded.
        suite_record["result"] = {"cases": case_seconds, "failures": failures,
                                  "wall_seconds": time.monotonic() - suite_started}
        suite_record["seconds"] = suite_record["result"]["wall_seconds"]
        path = bench.results / f"{suite_record['case']}.json"
        write_record(path, suite_record)
        print(f"bench: the suite took {suite_record['seconds']:.1f} s -> {path}", flush=True)
    if not args.no_report:
        subprocess.run([sys.executable, str(Path(__file__).with_name("report.py")), "--results", args.results],
                       check=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
