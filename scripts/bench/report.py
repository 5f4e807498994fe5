#!/usr/bin/python3
"""Regenerates docs/benchmarks.md and docs/img/bench_*.png from bench/results/*.json
(written by scripts/bench/bench.py). Nothing in the generated file is typed by hand:
the paper's figures come from the cases' "paper" fields, ours from the results.
A full run's result is used where present, otherwise the --quick one.
"""
import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MIB = 1 << 20


def load_results(folder):
    results = {}
    for path in sorted(Path(folder).glob("*.json")):
        record = json.loads(path.read_text())
        name = record["case"]
        # Prefer a full run over a quick one.
        if name in results and not results[name]["quick"] and record["quick"]:
            continue
        results[name] = record
    return results


def fmt_int(value):
    return "" if value is None else f"{int(value):,}"


def fmt_s(value):
    if value is None:
        return ""
    if value >= 100:
        return f"{value:.0f} s"
    if value >= 10:
        return f"{value:.1f} s"
    return f"{value:.2f} s"


def fmt_mib(value):
    return "" if value is None else f"{value / MIB:,.0f} MiB"


def fmt_f(value, digits=3):
    return "" if value is None else f"{value:.{digits}f}"


def pretty_duration(seconds):
    """The paper's durations: hours or minutes where it gives them."""
    if seconds is not None and seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    if seconds is not None and seconds >= 60:
        return f"{seconds / 60:.0f} min"
    return fmt_s(seconds)


def verdict(summary):
    if not summary:
        return "not run"
    state = "PASS" if summary.get("passed") else "FAIL"
    return f"{state}, {fmt_int(summary.get('violations'))} violations, {fmt_int(summary.get('intersecting_pairs'))} intersecting pairs"


def provenance(record):
    m = record["machine"]
    load = ", ".join(f"{x:.2f}" for x in record.get("load_average_before", []))
    mode = "--quick" if record["quick"] else "full"
    return (f"{record['date']}, commit {record['commit']}, {m['cores']} cores ({m['cpu_model']}), "
            f"{m['memory_bytes'] / (1 << 30):.0f} GiB, {mode} run, load average before {load}")


def timing_note(timing):
    if timing["runs"] > 1:
        return f"median of {timing['runs']}"
    return "1 run"


class Report:
    def __init__(self, results, image_dir):
        self.results = results
        self.image_dir = Path(image_dir)
        self.lines = []
        self.targets = []  # (issue, target, paper, ours, met)

    def out(self, text=""):
        self.lines.append(text)

    def table(self, header, rows):
        self.out("| " + " | ".join(header) + " |")
        self.out("|" + "---|" * len(header))
        for row in rows:
            self.out("| " + " | ".join(str(c) for c in row) + " |")
        self.out()

    def target(self, issue, text, paper, ours, met):
        status = "not measured in this run (the full run has it)" if met is None else (
            "met" if met else "**missed**")
        self.targets.append((issue, text, paper, ours, status))

    def case(self, name):
        record = self.results.get(name)
        if record is None:
            return None, None
        return record, record.get("result")

    def section_heading(self, title, record):
        self.out(f"## {title}")
        self.out()
        self.out(f"*{provenance(record)}.*")
        self.out()
        if "error" in record:
            self.out(f"**The case failed:** `{record['error'].splitlines()[0]}`")
            self.out()

    # ---- sections ---------------------------------------------------------
    def figures(self):
        rows = []
        for name, title in (("sphere", "sphere 32^3 (Fig. 7)"), ("sphere_boxes", "sphere-boxes 64^3 (Fig. 8)")):
            record, r = self.case(name)
            if not r:
                continue
            paper = r["paper"]
            e, s = r["extract"], r["simplify"]
            inner_out = s["report"]["output_inner_triangles"]
            rows.append([title, fmt_int(paper["midpoint_inner"]), fmt_int(s["report"]["input_inner_triangles"]),
                         fmt_int(e["report"]["triangles"]), fmt_int(paper["simplified_inner"]),
                         f"**{fmt_int(inner_out)}**", fmt_int(s["report"]["output_triangles"]),
                         fmt_s(paper.get("extract_seconds")) + " / " + fmt_s(paper.get("simplify_seconds"))
                         if paper.get("extract_seconds") else "",
                         f"{fmt_s(e['timing']['wall_seconds'])} / {fmt_s(s['timing']['wall_seconds'])} "
                         f"({timing_note(s['timing'])})",
                         f"{s['report']['quality']['min_angle_degrees']:.1f} deg",
                         verdict(r["verify_midpoint"]["summary"]), verdict(r["verify_simplified"]["summary"])])
            summary = r["verify_simplified"]["summary"]
            ok = summary.get("passed") and summary.get("violations") == 0
            self.target(5, f"{title}: at most {paper['simplified_inner']} inner triangles, verified",
                        fmt_int(paper["simplified_inner"]), fmt_int(inner_out),
                        inner_out <= paper["simplified_inner"] and ok)
            mid = r["verify_midpoint"]["summary"]
            self.target(4, f"{title}: midpoint surface verifies (0 violations, 0 intersections)",
                        fmt_int(paper["midpoint_inner"]) + " triangles",
                        f"{fmt_int(s['report']['input_inner_triangles'])} triangles, {verdict(mid)}",
                        mid.get("passed") and mid.get("violations") == 0 and mid.get("intersecting_pairs") == 0)
        if not rows:
            return
        record = self.results.get("sphere") or self.results.get("sphere_boxes")
        self.section_heading("The paper's figures: sphere and sphere-boxes", record)
        self.out("\"Inner\" leaves out the facets against the void outside the volume, as the paper's figures do. "
                 "Times are whole `grainmesh extract` / `grainmesh simplify` processes.")
        self.out()
        self.table(["case", "paper midpoint", "ours midpoint inner", "ours midpoint all", "paper simplified",
                    "ours simplified inner", "ours simplified all", "paper extract / simplify",
                    "ours extract / simplify", "smallest angle", "midpoint verify", "simplified verify"], rows)

    def interpolation_rows(self, ladder, label):
        names = {"nearest": "nearest slice", "distance": "signed distance (shape-based; Bertram, Slicer)",
                 "potts_no_grey": "Potts, no grey", "potts_grey": "Potts, grey"}
        rows = []
        for method in ("nearest", "distance", "potts_no_grey", "potts_grey"):
            entry = ladder.get(method)
            if not entry or not entry.get("score"):
                continue
            rows.append([label, names[method], fmt_f(entry["score"]["voxel_accuracy"]),
                         fmt_f(entry["score"]["mean_dice"]), fmt_s(entry["timing"]["wall_seconds"]),
                         timing_note(entry["timing"]), fmt_mib(entry["timing"]["peak_rss_bytes"])])
        return rows

    def interpolation(self):
        rows = []
        record, spiral = self.case("spiral")
        if spiral:
            rows += self.interpolation_rows(spiral["whole"], "spiral 128^3")
            rows += self.interpolation_rows(spiral["outer_arms"], "spiral 128^3, outer arms (r >= 40)")
            grey = spiral["outer_arms"]["potts_grey"]["score"]["voxel_accuracy"]
            plain = spiral["outer_arms"]["potts_no_grey"]["score"]["voxel_accuracy"]
            self.target(3, "spiral outer arms: the grey image helps", "Fig. 4 (e) vs (d)",
                        f"{grey:.3f} vs {plain:.3f}", grey > plain)
            seconds = spiral["whole"]["potts_grey"]["timing"]["wall_seconds"]
            self.target(3, "spiral 128^3 interpolation time (paper: 90 s)", "90 s", fmt_s(seconds), seconds <= 90)
        vrecord, voronoi = self.case("voronoi")
        if voronoi:
            label = f"voronoi {voronoi['size']}, {voronoi['grains']:,} grains"
            ladder = voronoi["interpolation"]
            rows += self.interpolation_rows(ladder, label)
            acc = {m: ladder[m]["score"]["voxel_accuracy"] for m in ladder if ladder[m].get("score")}
            if {"potts_grey", "potts_no_grey", "distance"} <= acc.keys():
                self.target(3, f"{label}: Potts with grey at least 0.94 voxel accuracy", "",
                            fmt_f(acc["potts_grey"]), acc["potts_grey"] >= 0.94)
                self.target(3, f"{label}: Potts without grey at least the distance method", "",
                            f"{acc['potts_no_grey']:.3f} vs {acc['distance']:.3f}",
                            acc["potts_no_grey"] >= acc["distance"])
            seconds = ladder["potts_grey"]["timing"]["wall_seconds"]
            full = voronoi["size"] == "800x213x71"
            self.target(3, "800x213x71 interpolation in at most 15 s (paper: 10 min)", "10 min",
                        fmt_s(seconds) if full else f"{voronoi['size']}: {fmt_s(seconds)}",
                        seconds <= 15 if full else None)
        rrecord, real = self.case("real")
        if real and "skipped" not in real:
            for name, entry in real.items():
                for keep, ladder in entry["keep_every"].items():
                    rows += self.interpolation_rows(ladder, f"{entry['file']}, every {keep}th slice kept".replace(
                        "every 2th", "every 2nd").replace("every 3th", "every 3rd"))
        if not rows:
            return
        self.section_heading("Boundary interpolation (paper section 4, Fig. 4, Table 1 BI)", record or vrecord)
        self.out("Voxel accuracy and mean per-region Dice on the slices that were not kept, against the ground "
                 "truth. Wall time is the whole `grainmesh interpolate` process including reading, writing and "
                 "scoring. The distance method is the shape-based interpolation a Slicer or Bertram et al. user "
                 "would run, implemented inside grainmesh as the reference it is.")
        self.out()
        if real and "skipped" in real:
            self.out(f"Real sections: skipped ({real['skipped']}).")
            self.out()
        self.table(["data", "method", "voxel accuracy", "mean Dice", "wall", "timing", "peak"], rows)
        self.plot_interpolation(rows)

    def interpolate_memory(self):
        record, r = self.case("interpolate_memory")
        if not r:
            return
        self.section_heading("Interpolation memory: a 10x taller stack", record)
        rows = [[row["size"], fmt_int(row["grains"]), fmt_s(row["timing"]["wall_seconds"]),
                 fmt_mib(row["timing"]["peak_rss_bytes"])] for row in r["rows"]]
        self.table(["stack", "grains", "wall", "peak RSS"], rows)
        base, tall = r["rows"][0]["timing"]["peak_rss_bytes"], r["rows"][1]["timing"]["peak_rss_bytes"]
        full = r["rows"][0]["size"] == "800x213x71"
        growth = tall / base - 1
        self.target(3, "10x taller stack: at most 20% more interpolation memory", "",
                    ("" if full else f"{r['rows'][0]['size']}: ") + f"{growth * 100:+.0f}%",
                    growth <= 0.2 if full else None)

    def surfaces(self):
        record, r = self.case("voronoi")
        if not r or "extract" not in r:
            return
        paper = r["paper"]
        e, s = r["extract"], r["simplify"]
        v = r["verify_simplified"]["summary"]
        self.section_heading(f"Surfaces of the Voronoi {r['size']}, {r['grains']:,} grains (Table 1 M, NM)", record)
        self.out("Potts-interpolated (grey) volume; in-memory `grainmesh extract` and `grainmesh simplify` "
                 "(1 run each). The paper's M column is its facet extraction including per-facet "
                 "simplification, NM the non-manifold pass.")
        self.out()
        reduction = s["report"]["input_triangles"] / max(1, s["report"]["output_triangles"])
        self.table(["", "paper (tantalum, 1 core 2.16 GHz)", "ours"], [
            ["midpoint triangles", fmt_int(paper["midpoint_triangles"]), fmt_int(e["report"]["triangles"])],
            ["extraction", pretty_duration(paper["extract_seconds"]) + " (with per-facet simplify)",
             f"{fmt_s(e['report']['extract_seconds'])} surface, {fmt_s(e['timing']['wall_seconds'])} whole command "
             f"({e['report']['triangles_per_second'] / 1e6:.2f} M triangles/s), {fmt_mib(e['timing']['peak_rss_bytes'])}"],
            ["simplified triangles", fmt_int(paper["simplified_triangles"]) + " (10.3x)",
             f"{fmt_int(s['report']['output_triangles'])} ({reduction:.1f}x)"],
            ["simplification", pretty_duration(paper["simplify_seconds"]) + " (NM only)",
             f"{fmt_s(s['report']['seconds'])}, {s['report']['collapses_per_second'] / 1e3:.1f} k collapses/s, "
             f"{fmt_mib(s['timing']['peak_rss_bytes'])}"],
            ["verify", "", verdict(v)],
            ["smallest angle", "", f"{s['report']['quality']['min_angle_degrees']:.1f} deg"],
        ])
        full = r["size"] == "800x213x71"
        ok = v.get("passed") and v.get("violations") == 0 and v.get("intersecting_pairs") == 0
        self.target(4, "800x213x71 midpoint surface in at most 10 s", "65 min (M)",
                    fmt_s(e["report"]["extract_seconds"]) if full else "",
                    e["report"]["extract_seconds"] <= 10 if full else None)
        self.target(5, "800x213x71: at least 10x fewer triangles, 0 violations, 0 intersections", "10.3x",
                    f"{reduction:.1f}x, {verdict(v)}" if full else f"{r['size']}: {reduction:.1f}x, {verdict(v)}",
                    reduction >= 10 and ok if full else None)
        self.target(5, "800x213x71 simplification in memory in at most 2 minutes", "77 min (M + NM)",
                    fmt_s(s["report"]["seconds"]) if full else f"{r['size']}: {fmt_s(s['report']['seconds'])}",
                    s["report"]["seconds"] <= 120 if full else None)
        tests = s["report"]["tests"]
        order = ["placement rule", "topology", "domain box", "inversion", "triangle quality", "boundary-edge segment",
                 "swept vertex", "interior element", "self-intersection"]
        rows = [[name, fmt_int(tests[name]["collapses_refused"]), fmt_int(tests[name]["moves_refused"]),
                 fmt_int(tests[name]["calls"]), fmt_s(tests[name]["seconds"])]
                for name in sorted(tests, key=lambda n: order.index(n) if n in order else len(order))]
        self.out("Where the simplification's time goes (per test, in the order the tests run; seconds summed over "
                 "threads):")
        self.out()
        self.table(["test", "collapses refused", "moves refused", "calls", "time"], rows)

    def verifier(self):
        record, r = self.case("verifier")
        if not r:
            return
        self.section_heading(f"The verifier on every voxel: Voronoi {r['size']}, {r['grains']:,} grains", record)
        t = r["verify"]["timing"]
        self.table(["midpoint triangles", "voxels checked", "result", "wall", "CPU", "peak"], [[
            fmt_int(r["extract"]["report"]["triangles"]), fmt_int(r["verify"]["summary"].get("checked_voxels")),
            verdict(r["verify"]["summary"]), fmt_s(t["wall_seconds"]), fmt_s(t["cpu_seconds"]),
            fmt_mib(t["peak_rss_bytes"])]])
        full = r["size"] == "256^3"
        self.target(4, "verifier: all voxels of a 256^3 volume well under a minute (we count at most 45 s)", "",
                    fmt_s(t["wall_seconds"]) if full else f"{r['size']}: {fmt_s(t['wall_seconds'])}",
                    t["wall_seconds"] <= 45 if full else None)

    def run(self):
        record, r = self.case("run")
        if not r:
            for text, paper in (("800x213x71 `grainmesh run` in at most 3 minutes", "87 min"),
                                ("800x213x71 run: peak memory at most 1 GiB", "2 GB machine"),
                                ("800x213x71 run: verified, at least 10x fewer triangles", "10.3x")):
                self.targets.append((6, text, paper, "", "not measured: the `run` case is not in these results"))
            return
        self.section_heading(f"`grainmesh run`: the whole pipeline, Voronoi {r['size']}, every 5th slice, grey "
                             f"guide, memory_limit {r['memory_limit']}", record)
        report = r.get("report")
        timing = r["timing"]
        if not report:
            self.out(f"The run failed (exit {timing['exit_code']}); see its log (`{timing['command']}`).")
            self.out()
            self.target(6, f"{r['size']} `grainmesh run` within 3 min and 1 GiB, verified", "87 min",
                        f"failed, exit {timing['exit_code']}", False)
            return
        rows = []
        stages = report.get("stages", {})
        order = ["ingest", "interpolate", "facet_index", "facets", "glue", "blocks", "simplify", "outputs", "verify"]
        for stage in sorted(stages, key=lambda name: order.index(name) if name in order else len(order)):
            data = stages[stage]
            counts = ", ".join(
                f"{k} {'yes' if v else 'no'}" if isinstance(v, bool) else f"{k} {v:,}" if isinstance(v, int)
                else f"{k} {v}" for k, v in data.items()
                if k not in ("seconds", "peak_memory_bytes", "input") and not isinstance(v, (dict, list, float)))
            rows.append([stage, fmt_s(data.get("seconds")), fmt_mib(data.get("peak_memory_bytes")), counts])
        self.table(["stage", "time", "peak so far", "counts"], rows)
        verify = report.get("stages", {}).get("verify", {})
        mid, out = report.get("midpoint_triangles", 0), report.get("output_triangles", 0)
        reduction = mid / max(1, out)
        self.out(f"Whole run: {fmt_s(timing['wall_seconds'])} wall, peak RSS {fmt_mib(timing['peak_rss_bytes'])}, "
                 f"{fmt_int(mid)} midpoint -> {fmt_int(out)} triangles ({reduction:.1f}x). Paper: about 87 min, "
                 f"at most {fmt_int(r['paper']['max_triangles_in_memory'])} triangles in memory.")
        self.out()
        sizes = r.get("sizes")
        if sizes:
            self.out("Output sizes of this surface: " + ", ".join(
                f"{k.replace('_bytes', '').replace('_', ' ')} {v / MIB:.2f} MiB" for k, v in sizes.items()) + ".")
            self.out()
        full = r["size"] == "800x213x71"
        ok = verify.get("passed") and verify.get("violations") == 0 and verify.get("intersecting_pairs") == 0
        where = "" if full else f"{r['size']}: "
        self.target(6, "800x213x71 `grainmesh run` in at most 3 minutes", "87 min",
                    where + fmt_s(timing["wall_seconds"]), timing["wall_seconds"] <= 180 if full else None)
        self.target(6, "800x213x71 run: peak memory at most 1 GiB", "2 GB machine",
                    where + fmt_mib(timing["peak_rss_bytes"]), timing["peak_rss_bytes"] <= (1 << 30) if full else None)
        self.target(6, "800x213x71 run: verified, at least 10x fewer triangles", "10.3x",
                    where + f"{reduction:.1f}x, {'PASS' if verify.get('passed') else 'FAIL or not run'}",
                    ok and reduction >= 10 if full else None)

    def real_pipeline(self):
        record, real = self.case("real")
        if not real or "skipped" in real:
            return
        rows = []
        for name, entry in real.items():
            run = entry["pipeline_keep_every_5"]
            report = run.get("report") or {}
            verify = report.get("stages", {}).get("verify", {})
            rows.append([entry["file"], fmt_int(report.get("midpoint_triangles")),
                         fmt_int(report.get("output_triangles")), fmt_s(run["timing"]["wall_seconds"]),
                         fmt_mib(run["timing"]["peak_rss_bytes"]),
                         "PASS" if verify.get("passed") else "FAIL or not run",
                         ", ".join(f"{k.replace('_bytes', '')} {v / 1024:.0f} KiB"
                                   for k, v in (run.get("sizes") or {}).items())])
        self.section_heading("The whole pipeline on the real sections (every 5th slice, Potts with grey)", record)
        self.table(["data", "midpoint triangles", "output triangles", "wall", "peak", "verify", "sizes"], rows)

    def peers(self):
        record, r = self.case("peers")
        if not r:
            return
        self.section_heading("Peers on the same midpoint surfaces (paper Fig. 7's argument)", record)
        self.out("meshoptimizer (`scripts/peers/meshopt_peer.cpp`, Debian's libmeshoptimizer-dev): 10 plain "
                 "Laplacian steps, then `meshopt_simplify` per facet with the facet borders locked, at grainmesh's "
                 "triangle count, or with a 1% error bound. VTK (`scripts/peers/vtk_peer.py`, Debian's "
                 "python3-vtk9): discrete marching cubes, windowed-sinc smoothing, quadric decimation per label "
                 "pair. Every output is judged by `grainmesh verify` against the same volume. Hausdorff is to "
                 "the midpoint surface, in voxels. Time is each method's compute time without I/O.")
        self.out()
        rows = []
        for name, entry in r.items():
            if not entry.get("meshopt_built"):
                rows.append([name, "meshopt peer not built (libmeshoptimizer-dev missing)", "", "", "", "", "", ""])
            if not entry.get("vtk_available"):
                rows.append([name, "VTK peer skipped (python3-vtk9 / python3-h5py missing)", "", "", "", "", "", ""])
            for method in entry["methods"]:
                verify = method.get("verify") or {}
                full = method.get("verify_report") or {}
                edges = full.get("edges", {})
                hausdorff = (full.get("hausdorff") or {}).get("max")
                rows.append([name, method["method"], fmt_int(method["triangles"]), fmt_s(method["seconds"]),
                             fmt_int(verify.get("violations")), fmt_int(verify.get("intersecting_pairs")),
                             f"{fmt_int(edges.get('open'))} / {fmt_int(edges.get('non_manifold'))}",
                             fmt_f(hausdorff, 2)])
        self.table(["volume", "method", "triangles", "time", "violations", "intersecting pairs",
                    "open / non-manifold edges", "Hausdorff"], rows)
        for name, entry in r.items():
            methods = entry["methods"]
            if len(methods) < 2:
                continue
            ours = methods[0]
            peers = [m for m in methods if not m["method"].startswith("grainmesh")]
            worst_peer = min((m.get("verify") or {}).get("violations") or 0 for m in peers) if peers else None
            self.target(5, f"peers on {name}: ours 0 violations where Laplacian + decimation misplaces voxels",
                        "Fig. 7", f"ours {fmt_int(ours['verify']['violations'])}; fewest among peers "
                        f"{fmt_int(worst_peer)}",
                        ours["verify"]["violations"] == 0 and ours["verify"]["intersecting_pairs"] == 0)

    def scaling(self):
        record, r = self.case("scaling")
        if not r:
            return
        self.section_heading("Scaling: Voronoi volumes of 1x, 4x, 16x the voxels", record)
        self.out("One grain per 637 voxels (the tantalum density), every 5th slice, 1 run each.")
        self.out()
        rows = []
        for row in r["rows"]:
            rows.append([row["size"], fmt_int(row["voxels"]), fmt_int(row["grains"]),
                         f"{fmt_s(row['interpolate']['timing']['wall_seconds'])} / "
                         f"{fmt_mib(row['interpolate']['timing']['peak_rss_bytes'])}",
                         f"{fmt_s(row['extract']['timing']['wall_seconds'])} / "
                         f"{fmt_mib(row['extract']['timing']['peak_rss_bytes'])}",
                         f"{fmt_s(row['simplify']['timing']['wall_seconds'])} / "
                         f"{fmt_mib(row['simplify']['timing']['peak_rss_bytes'])}",
                         f"{fmt_int(row['extract']['report']['triangles'])} -> "
                         f"{fmt_int(row['simplify']['report']['output_triangles'])}",
                         verdict(row["verify_simplified"]["summary"])])
        self.table(["size", "voxels", "grains", "interpolate (wall / peak)", "extract", "simplify", "triangles",
                    "verify"], rows)
        self.plot_scaling(r["rows"])

    # ---- plots --------------------------------------------------------------
    def plotting(self):
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            return plt
        except ImportError:
            self.out("*(plots skipped: python3-matplotlib is not installed)*")
            self.out()
            return None

    def plot_scaling(self, rows):
        plt = self.plotting()
        if plt is None or len(rows) < 2:
            return
        voxels = [row["voxels"] for row in rows]
        figure, axes = plt.subplots(figsize=(6, 4))
        for stage in ("interpolate", "extract", "simplify"):
            axes.loglog(voxels, [row[stage]["timing"]["wall_seconds"] for row in rows], marker="o", label=stage)
        axes.set_xlabel("voxels")
        axes.set_ylabel("wall seconds")
        axes.set_title("grainmesh stage times vs volume size")
        axes.legend()
        axes.grid(True, which="both", alpha=0.3)
        path = self.image_dir / "bench_scaling.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.tight_layout()
        figure.savefig(path, dpi=100)
        plt.close(figure)
        self.out("![stage times vs volume size](img/bench_scaling.png)")
        self.out()

    def plot_interpolation(self, rows):
        plt = self.plotting()
        if plt is None or not rows:
            return
        datasets = []
        for row in rows:
            if row[0] not in datasets:
                datasets.append(row[0])
        methods = []
        for row in rows:
            if row[1] not in methods:
                methods.append(row[1])
        figure, axes = plt.subplots(figsize=(9, 0.5 * len(datasets) + 2))
        height = 0.8 / max(1, len(methods))
        for mi, method in enumerate(methods):
            values = []
            for dataset in datasets:
                match = [float(row[2]) for row in rows if row[0] == dataset and row[1] == method]
                values.append(match[0] if match else 0)
            axes.barh([i + mi * height for i in range(len(datasets))], values, height=height, label=method)
        axes.set_yticks([i + 0.4 - height / 2 for i in range(len(datasets))])
        axes.set_yticklabels(datasets, fontsize=7)
        axes.set_xlim(0.5, 1.0)
        axes.set_xlabel("voxel accuracy on the removed slices")
        axes.invert_yaxis()
        axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))
        figure.tight_layout()
        path = self.image_dir / "bench_interpolation.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=100)
        plt.close(figure)
        self.out("![interpolation accuracy](img/bench_interpolation.png)")
        self.out()

    # ---- the document ---------------------------------------------------------
    def render(self):
        body_start = len(self.lines)
        self.figures()
        self.interpolation()
        self.interpolate_memory()
        self.surfaces()
        self.verifier()
        self.run()
        self.real_pipeline()
        self.peers()
        self.scaling()
        body = self.lines[body_start:]
        self.lines = self.lines[:body_start]
        header = [
            "# Benchmarks",
            "",
            "<!-- Generated by scripts/bench.sh (scripts/bench/report.py) from bench/results/*.json: do not edit by "
            "hand. -->",
            "",
            "Generated by `scripts/bench.sh` (full) or `scripts/bench.sh --quick` from `bench/results/*.json`; "
            "the commands behind every figure are in those files and in `scripts/bench/bench.py`. The history of "
            "one-off measurements and the variants tried is in [benchmark_log.md](benchmark_log.md).",
            "",
            "**Machine note:** this VM reports 2 cores. While these results were taken, other jobs were "
            "running (the load average before each case is given), and two CPU-bound processes together took "
            "about twice as long as one: wall time was close to CPU time, so parallel speedup hardly shows. "
            "The paper's times are from a single-threaded 2.16 GHz Intel Core Duo with 2 GB.",
            "",
            "## Targets of the issues",
            "",
        ]
        target_lines = ["| issue | target | paper | ours | status |", "|---|---|---|---|---|"]
        for issue, text, paper, ours, met in sorted(self.targets, key=lambda t: t[0]):
            target_lines.append(f"| {issue} | {text} | {paper} | {ours} | {met} |")
        if not self.targets:
            target_lines.append("| | no results yet | | | |")
        return "\n".join(header + target_lines + [""] + body).rstrip() + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--results", default=str(ROOT / "bench" / "results"))
    parser.add_argument("--output", default=str(ROOT / "docs" / "benchmarks.md"))
    args = parser.parse_args()
    results = load_results(args.results)
    if not results:
        print(f"report: no results in {args.results}", file=sys.stderr)
        return 1
    output = Path(args.output)
    text = Report(results, output.parent / "img").render()
    temporary = output.with_suffix(".md.tmp")
    temporary.write_text(text)
    temporary.replace(output)
    print(f"report: wrote {output} from {len(results)} case results")
    return 0


if __name__ == "__main__":
    sys.exit(main())
