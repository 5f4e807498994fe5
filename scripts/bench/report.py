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


def percentile(values, fraction):
    """Linear interpolation between the closest ranks (numpy's default)."""
    ordered = sorted(values)
    position = fraction * (len(ordered) - 1)
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def dynamic_makespan(costs, ranks):
    """The dynamic hand-out: units in descending cost, each to the rank that
    becomes free first; returns the time the last rank finishes."""
    free = [0.0] * ranks
    for cost in sorted(costs, reverse=True):
        earliest = min(range(ranks), key=lambda r: free[r])
        free[earliest] += cost
    return max(free)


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

    def target(self, issue, text, paper, ours, met, status=None):
        """met: True/False/None (None: not measured at this size); status:
        a text that replaces met for rows without a threshold ("measured")."""
        if status is None:
            status = "not measured in this run (the full run has it)" if met is None else (
                "met" if met else "**missed**")
        self.targets.append((issue, text, paper, ours, status))

    def failed_commands(self):
        """(case, command, exit code) of every timed command that did not exit 0:
        a failed verification (exit 6) must not hide in a table cell."""
        failed = []

        def walk(node, case):
            if isinstance(node, dict):
                if "command" in node and node.get("exit_code") not in (0, None):
                    failed.append((case, node["command"], node["exit_code"]))
                for value in node.values():
                    walk(value, case)
            elif isinstance(node, list):
                for value in node:
                    walk(value, case)
        for name, record in sorted(self.results.items()):
            walk(record.get("result"), name)
        return failed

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

    def run_section(self, record, r, title, target_text, paper):
        """The heading and stage table of a run case; its report.json, or None
        after noting a failed run (exit code and message) and its target missed."""
        self.section_heading(title, record)
        report = r.get("report")
        if report:
            self.run_stages(report)
            return report
        timing, error = r["timing"], r.get("error")
        self.out(f"The run failed (exit {timing['exit_code']}, `{timing['command']}`)" +
                 (f": \"{error}\"" if error else "; see its log") + ".")
        self.out()
        self.target(6, target_text, paper, f"failed, exit {timing['exit_code']}", False)
        return None

    def run_stages(self, report):
        """The stage table of one run's report.json and its block rounds."""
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
        blocks = stages.get("blocks", {})
        if "simplify_seconds" in blocks:
            self.out(f"Block time: reading cells {fmt_s(blocks.get('load_seconds'))}, labels "
                     f"{fmt_s(blocks.get('domain_seconds'))}, simplification {fmt_s(blocks.get('simplify_seconds'))} "
                     f"(of which serial phases {fmt_s(blocks.get('simplify_serial_seconds'))}), writing back "
                     f"{fmt_s(blocks.get('store_seconds'))}.")
            self.out()
        rounds = stages.get("blocks", {}).get("rounds") or []
        if rounds:
            self.out("Block rounds (two passes each; another round while the result is too large for the final "
                     "whole-surface pass and the last round removed at least 10%): " + "; ".join(
                         f"round {x['round']}: {x['block_voxels']}-voxel blocks, " +
                         (f"{fmt_int(x['output_triangles'])} triangles, done by an earlier process" if x.get("from_store")
                          else f"{fmt_int(x['blocks'])} blocks, {fmt_int(x['input_triangles'])} -> "
                          f"{fmt_int(x['output_triangles'])} triangles in {fmt_s(x['seconds'])}"
                          + (f" ({fmt_int(x['blocks_from_store'])} of them by an earlier process)"
                             if x.get("blocks_from_store") else ""))
                         for x in rounds) + ".")
            self.out()

    def run(self):
        record, r = self.case("run")
        if not r:
            for text, paper in (("800x213x71 `grainmesh run` in at most 3 minutes", "87 min"),
                                ("800x213x71 run: peak memory at most 1 GiB", "2 GB machine"),
                                ("800x213x71 run: verified, at least 10x fewer triangles", "10.3x")):
                self.targets.append((6, text, paper, "", "not measured: the `run` case is not in these results"))
            return
        report = self.run_section(record, r, f"`grainmesh run`: the whole pipeline, Voronoi {r['size']}, every 5th "
                                  f"slice, grey guide, memory_limit {r['memory_limit']}",
                                  f"{r['size']} `grainmesh run` within 3 min and 1 GiB, verified", "87 min")
        if not report:
            return
        timing = r["timing"]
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
                    where + f"{reduction:.1f}x, {verdict(verify)}",
                    ok and reduction >= 10 if full else None)
        # Per-facet + glue against the in-memory whole-surface result on the same input (the voronoi case).
        _, memory = self.case("voronoi")
        if memory and memory.get("size") == r["size"]:
            in_memory = memory["simplify"]["report"]["output_triangles"]
            memory_ok = memory["verify_simplified"]["summary"].get("violations") == 0
            gap = abs(out - in_memory) / max(1, in_memory)
            self.target(6, "800x213x71: run (per facet + glue) and in-memory result both 0 violations, triangle counts "
                        "within 5%", "", where + f"{fmt_int(out)} vs {fmt_int(in_memory)} ({100 * gap:.1f}%), "
                        f"{'both 0 violations' if ok and memory_ok else 'violations'}",
                        ok and memory_ok and gap <= 0.05 if full else None)

    def run_large(self):
        text = "1024x1024x256, about 60,000 grains, `memory_limit = \"2GiB\"`: peak RSS at most 2 GiB, verified"
        record, r = self.case("run_large")
        if not r:
            self.targets.append((6, text, "", "", "not measured: the `run_large` case is not in these results"))
            return
        title = (f"`grainmesh run` at 1024x1024x256: Voronoi, {fmt_int(r['grains'])} grains, every 5th slice, "
                 f"grey guide, memory_limit {r['memory_limit']}")
        processes = r.get("processes") or [r["timing"]]
        if r.get("interrupted"):
            self.section_heading(title, record)
            self.out(f"Interrupted (exit 5) after {len(processes)} process(es), {fmt_s(r['timing']['wall_seconds'])} "
                     f"wall so far, peak RSS {fmt_mib(r['timing']['peak_rss_bytes'])}; `scripts/bench.sh --only "
                     f"run_large --resume` continues it.")
            self.out()
            self.target(6, text, "", "not finished yet", False)
            return
        report = self.run_section(record, r, title, text, "")
        if not report:
            return
        timing = r["timing"]
        limit = 2 << 30
        verify = report.get("stages", {}).get("verify", {})
        mid, out = report.get("midpoint_triangles", 0), report.get("output_triangles", 0)
        spread = f" in {len(processes)} processes (`--resume`; peak of the largest)" if len(processes) > 1 else ""
        if len(processes) > 1:
            self.out("The run's processes (a resumed run's stage table above has the stages of earlier processes "
                     "from its work manifest, and the last process's own times):")
            self.out()
            self.table(["process", "command", "wall", "CPU", "peak RSS", "exit"],
                       [[str(i + 1), f"`{p['command']}`", fmt_s(p["wall_seconds"]), fmt_s(p["cpu_seconds"]),
                         fmt_mib(p["peak_rss_bytes"]), str(p["exit_code"])] for i, p in enumerate(processes)])
        self.out(f"Whole run{spread}: {fmt_s(timing['wall_seconds'])} wall, {fmt_s(timing['cpu_seconds'])} CPU, "
                 f"peak RSS {fmt_mib(timing['peak_rss_bytes'])}, {fmt_int(mid)} midpoint -> {fmt_int(out)} triangles "
                 f"({mid / max(1, out):.1f}x).")
        self.out()
        ok = verify.get("passed") and verify.get("violations") == 0 and verify.get("intersecting_pairs") == 0
        verified = f"{'PASS 0/0' if ok else 'verification failed or not run'}"
        peak = timing["peak_rss_bytes"]
        separate = r.get("separate_verify")
        if separate and not ok:
            vr, vt = separate.get("report") or {}, separate["timing"]
            sep = vr.get("separation", {})
            pairs = vr.get("intersections", {}).get("intersecting_pairs")
            ok = bool(vr.get("passed")) and sep.get("violations") == 0 and pairs == 0
            verified = (f"{'PASS' if ok else 'FAIL'} {sep.get('violations')}/{pairs} by a separate `grainmesh "
                        f"verify` (peak {fmt_mib(vt['peak_rss_bytes'])})")
            self.out(f"The run skipped verification for the budget (\"{verify.get('skipped')}\"); `{vt['command']}` "
                     f"took {fmt_s(vt['wall_seconds'])}, peak RSS {fmt_mib(vt['peak_rss_bytes'])}: {verified}.")
            self.out()
            peak = max(peak, vt["peak_rss_bytes"])
        self.target(6, text, "", f"{fmt_mib(timing['peak_rss_bytes'])}, {verified}", bool(ok) and peak <= limit)

    def cluster(self):
        record, r = self.case("cluster")
        if record is not None and not r:
            self.section_heading("Distributed runs (issue 8)", record)
            return
        if not r:
            return
        self.section_heading(f"Distributed runs (issue 8): Voronoi {r['size']}, {r['grains']:,} grains, every 5th "
                             f"slice, to the end of the facet stage", record)
        one, two = r["one_rank"], r.get("two_ranks") or {}
        full = r["size"] == "800x213x71"
        where = "" if full else f"{r['size']}: "
        status = "measured" if full else "measured at the --quick size"
        self.out(f"`grainmesh run --stop-after facets` with resources.memory_limit {r['memory_limit']}, each run in a "
                 "fresh output folder, 1 run each: (a) one process with all threads, (b) `mpirun -np 2` with "
                 "`resources.threads=1`: the interpolation gaps and the facet units (about 8 per rank, facets grouped by estimated cost) "
                 "handed out over the ranks. CPU is summed over mpirun's ranks; peak RSS is the largest single "
                 "process (os.wait4). The commands:")
        self.out()
        for entry in (one, two):
            if "timing" in entry:
                self.out(f"    {entry['timing']['command']}")
        self.out()
        if "skipped" in two:
            self.out(f"Run (b) skipped: {two['skipped']}.")
            self.out()
        rows = []
        for label, entry in (("(a) 1 rank x all threads", one), ("(b) 2 ranks x 1 thread", two)):
            t = entry.get("timing")
            if not t:
                continue
            label = label.replace("all threads", f"{entry.get('threads_per_rank')} threads")
            rows.append([label, fmt_s(t["wall_seconds"]), fmt_s(t["cpu_seconds"]), fmt_mib(t["peak_rss_bytes"]),
                         "" if t["exit_code"] == 0 else f"exit {t['exit_code']}"])
        speedup = None
        if one.get("timing") and two.get("timing"):
            speedup = one["timing"]["wall_seconds"] / two["timing"]["wall_seconds"]
        self.table(["run", "wall", "CPU", "peak RSS", "note"], rows)
        if speedup:
            self.out(f"Speed-up of (b) over (a): {speedup:.2f}x (same 2 cores, so this only shows what the hand-out "
                     "costs or saves against threads).")
            self.out()
        if one.get("timing") and two.get("timing"):
            self.target(8, "800x213x71 to the end of the facet stage: wall of 1 rank x all threads and 2 ranks x 1 "
                        "thread", "", where + f"{fmt_s(one['timing']['wall_seconds'])} / "
                        f"{fmt_s(two['timing']['wall_seconds'])} ({speedup:.2f}x)", None, status=status)

        volume_b = (two.get("manifest") or {}).get("volume") or {}
        facets_b = (two.get("manifest") or {}).get("facets") or {}
        volume_a = (one.get("manifest") or {}).get("volume") or {}
        gaps = volume_b.get("gap_seconds") or volume_a.get("gap_seconds")
        gap_source = "(b)" if volume_b.get("gap_seconds") else "(a)"
        units = facets_b.get("unit_seconds")
        rows = []
        for label, costs in ((f"interpolation gaps {gap_source}", gaps), ("facet units (b)", units)):
            if not costs:
                missing = "run (b) skipped" if "skipped" in two else "not recorded by this build"
                rows.append([label, missing, "", "", "", "", "", "", ""])
                continue
            mean = sum(costs) / len(costs)
            rows.append([label, fmt_int(len(costs)), fmt_s(min(costs)), fmt_s(percentile(costs, 0.5)), fmt_s(mean),
                         fmt_s(percentile(costs, 0.9)), fmt_s(max(costs)), fmt_s(sum(costs)),
                         f"{max(costs) / mean:.2f}" if mean > 0 else ""])
        self.out("Unit costs as measured (seconds each unit took on its rank; a gap is the Potts solve between two "
                 "kept slices, a facet unit the extraction and per-facet simplification of a group of facets that "
                 "end in one slab of cube layers):")
        self.out()
        self.table(["units", "count", "min", "median", "mean", "p90", "max", "sum", "max/mean"], rows)

        ranks = facets_b.get("ranks")
        unit_ranks = facets_b.get("unit_ranks")
        if units and unit_ranks and ranks:
            busy = [0.0] * ranks
            counts = [0] * ranks
            for seconds, rank in zip(units, unit_ranks):
                busy[rank] += seconds
                counts[rank] += 1
            mean_busy = sum(busy) / ranks
            balance = max(busy) / mean_busy if mean_busy > 0 else None
            gap_units = volume_b.get("gap_units") or {}
            gap_note = ""
            if gap_units.get("units") is not None:
                rank0 = gap_units.get("rank0_units", 0)
                gap_note = (f" Gaps: rank 0 solved {rank0} of {gap_units['units']}, the other rank(s) "
                            f"{gap_units['units'] - rank0} (the manifest names no rank per gap).")
            self.table(["rank", "facet units", "busy"],
                       [[rank, counts[rank], fmt_s(busy[rank])] for rank in range(ranks)])
            phases = ""
            if facets_b.get("units_seconds") is not None:
                phases = (f"; the hand-out phase took {fmt_s(facets_b['units_seconds'])} wall, the import of the "
                          f"unit files into the store {fmt_s(facets_b.get('import_seconds'))}")
            self.out(f"Load balance of the facet units in (b): max/mean busy = {balance:.3f}{phases}.{gap_note}")
            self.out()
            self.target(8, "800x213x71, 2 ranks: load balance of the facet units (max/mean busy seconds)", "",
                        where + f"{balance:.3f} (busy " + " / ".join(fmt_s(x) for x in busy) + ")", None,
                        status=status)

        gap_wall = (volume_b.get("gap_units") or {}).get("seconds")
        units_wall = facets_b.get("units_seconds")
        if not (gaps and units and gap_wall is not None and units_wall is not None and two.get("timing")):
            self.out("Projected efficiency: not computed (run (b) or its unit times are missing from these results).")
            self.out()
            return
        serial = two["timing"]["wall_seconds"] - gap_wall - units_wall
        rest, rest_note = self.cluster_rest(r)
        counts = [1, 2, 16, 64, 256]

        def model(serial_part, p):
            time = serial_part + dynamic_makespan(gaps, p) + dynamic_makespan(units, p)
            t1 = serial_part + sum(gaps) + sum(units)
            return time, t1 / (p * time)

        rows = []
        for label, serial_part in (("distributed stages", serial), ("whole run", None if rest is None else
                                                                       serial + rest)):
            if serial_part is None:
                rows.append([label, "not measured"] + [""] * len(counts))
                continue
            cells = []
            for p in counts:
                time, efficiency = model(serial_part, p)
                cells.append(f"{efficiency * 100:.0f}% ({fmt_s(time)})")
            rows.append([label, fmt_s(serial_part)] + cells)
        model2 = model(serial, 2)[0]
        self.out("Projected parallel efficiency from the measured unit costs: the dynamic hand-out is simulated "
                 "(units in descending measured seconds, each to the rank that becomes free first), separately for "
                 "the gaps and for the facet units; T(P) = S + M_gaps(P) + M_facets(P), T1 = S + sum(gaps) + "
                 "sum(facet units), efficiency = T1 / (P T(P)). S, the serial part, is (b)'s wall minus its two "
                 f"hand-out phases ({fmt_s(two['timing']['wall_seconds'])} - {fmt_s(gap_wall)} - "
                 f"{fmt_s(units_wall)} = {fmt_s(serial)}: start-up, rank 0 writing the volume, the facet index, the "
                 "import). **The model covers the distributed stages only** (volume and facets) and assumes one "
                 "core per rank and no contention; it ignores start-up and communication growing with P. "
                 f"Check: at P = 2 it gives {fmt_s(model2)} against the measured "
                 f"{fmt_s(two['timing']['wall_seconds'])}. "
                 f"The 'whole run' row adds to S the rank-0-only rest of a complete run (glue, blocks, simplify, "
                 f"outputs, verify): {rest_note}.")
        self.out()
        self.table(["model", "S"] + [f"P = {p}" for p in counts], rows)
        t = two["timing"]
        core_share = t["cpu_seconds"] / (two["ranks"] * t["wall_seconds"])
        load = ", ".join(f"{x:.2f}" for x in record.get("load_average_before", []))
        self.out(f"With {len(gaps)} gaps and {len(units)} facet units, no stage has work for more ranks than that: "
                 f"beyond, T(P) stays at S + the largest gap + the largest facet unit "
                 f"({fmt_s(serial + max(gaps) + max(units))}). A run on P ranks makes about 8P facet units, so its "
                 "units would be smaller than these: the rows beyond P = 2 are a lower bound from the 2-rank "
                 "grouping, not a projection of a 16-rank grouping. The unit seconds are wall seconds on this shared "
                 f"machine: in (b) each rank got {core_share * 100:.0f}% of a core on average (load average before "
                 f"{load}), so they include waiting for a core; the efficiencies rest on the units' relative costs, "
                 "and the 'whole run' rest comes from another run at another load.")
        self.out()
        efficiency = {p: model(serial, p)[1] for p in (16, 64, 256)}
        ours = " / ".join(f"{efficiency[p] * 100:.0f}%" for p in (16, 64, 256))
        self.target(8, "800x213x71: projected parallel efficiency of the distributed stages at 16 / 64 / 256 ranks "
                    "(from the measured unit costs)", "", where + ours, None, status=status)
        if rest is not None:
            whole = " / ".join(f"{model(serial + rest, p)[1] * 100:.0f}%" for p in (16, 64, 256))
            self.target(8, "800x213x71: projected parallel efficiency of the whole run at 16 / 64 / 256 ranks "
                        "(rank 0's rest from the `run` case)", "", where + whole, None, status=status)
        self.plot_cluster(units, gaps, serial, rest, model)

    def cluster_rest(self, cluster):
        """Seconds of a complete run after the facet stage (rank 0 alone), from
        the `run` case's report when it has the cluster case's size."""
        record, run = self.case("run")
        if not run or not run.get("report"):
            return None, "not measured (no `run` case with a report in these results)"
        if run.get("size") != cluster["size"]:
            return None, (f"not measured at this size (the `run` case is {run.get('size')}, this case "
                          f"{cluster['size']})")
        stages = run["report"].get("stages", {})
        parts = {name: stages[name]["seconds"] for name in ("glue", "blocks", "simplify", "outputs", "verify")
                 if name in stages and stages[name].get("seconds") is not None}
        rest = sum(parts.values())
        mode = "--quick" if record["quick"] else "full"
        return rest, (f"{fmt_s(rest)} from the `run` case ({mode} run, commit {record['commit']}, memory_limit "
                      f"{run.get('memory_limit')}, all threads of this machine: " +
                      ", ".join(f"{name} {fmt_s(seconds)}" for name, seconds in parts.items()) + ")")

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
                         verdict(verify),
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

    def plot_cluster(self, units, gaps, serial, rest, model):
        plt = self.plotting()
        if plt is None:
            return
        figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
        left.hist(units, bins=min(30, max(5, len(units))), color="tab:blue", label="facet units")
        left.set_xlabel("seconds per unit (measured, run (b))")
        left.set_ylabel("units")
        left.set_title(f"{len(units)} facet units")
        left.grid(True, alpha=0.3)
        ranks = [2 ** k for k in range(9)]
        right.semilogx(ranks, [model(serial, p)[1] * 100 for p in ranks], marker="o", base=2,
                       label="distributed stages")
        if rest is not None:
            right.semilogx(ranks, [model(serial + rest, p)[1] * 100 for p in ranks], marker="s", base=2,
                           label="whole run")
        right.set_xticks(ranks)
        right.set_xticklabels([str(p) for p in ranks])
        right.set_xlabel("ranks")
        right.set_ylabel("projected parallel efficiency (%)")
        right.set_ylim(0, 105)
        right.set_title("dynamic hand-out of the measured unit costs")
        right.legend()
        right.grid(True, which="both", alpha=0.3)
        figure.tight_layout()
        path = self.image_dir / "bench_cluster.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=100)
        plt.close(figure)
        self.out("![facet unit costs and projected efficiency](img/bench_cluster.png)")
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
    def suite(self):
        limits = {"suite_quick": ("`scripts/bench.sh --quick` in under 10 minutes", 600),
                  "suite": ("`scripts/bench.sh` (full) in under an hour", 3600)}
        measured = [name for name in limits if name in self.results]
        for name, (text, limit) in limits.items():
            if name not in self.results:
                self.targets.append((7, text, "", "", "not measured: no whole-suite result in bench/results"))
                continue
            record = self.results[name]
            seconds = record["result"]["wall_seconds"]
            self.target(7, text + f" ({record['date']}, commit {record['commit']})", "",
                        f"{pretty_duration(seconds)} ({seconds:.0f} s)", seconds <= limit and
                        record["result"]["failures"] == 0)
        if not measured:
            return
        self.out("## The suite's own time")
        self.out()
        self.out("Wall time of each case in the last whole-suite runs (`bench.py` without `--only`; setup and build "
                 "excluded). A case rerun alone later has its own date in its section.")
        self.out()
        cases = []
        for name in measured:
            for case in self.results[name]["result"]["cases"]:
                if case not in cases:
                    cases.append(case)
        rows = []
        for case in cases:
            rows.append([case] + [fmt_s(self.results[name]["result"]["cases"].get(case)) for name in measured])
        rows.append(["**all**"] + [fmt_s(self.results[name]["result"]["wall_seconds"]) for name in measured])
        self.table(["case"] + [("quick" if name == "suite_quick" else "full") +
                               f" ({self.results[name]['date']}, {self.results[name]['commit']})"
                               for name in measured], rows)
        for name in measured:
            if self.results[name].get("note"):
                self.out(f"Note on the {'quick' if name == 'suite_quick' else 'full'} run: {self.results[name]['note']}")
                self.out()

    def render(self):
        body_start = len(self.lines)
        self.figures()
        self.interpolation()
        self.interpolate_memory()
        self.surfaces()
        self.verifier()
        self.run()
        self.run_large()
        self.cluster()
        self.real_pipeline()
        self.peers()
        self.scaling()
        self.suite()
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
            "**Machine note:** this VM reports 2 cores. Some of these results were taken while other jobs were "
            "running: the load average before each case is given, and a value near 2 means another CPU-bound "
            "process shared the machine (session 8's 533 s in-memory simplification and 737 s run were such; "
            "alone they took 410.6 s and 583.4 s, benchmark_log.md, session 10). "
            "A value near 2 can also be left over from a job that had just ended (the test suite before "
            "session 11's voronoi and run cases). "
            "The paper's times are from a single-threaded 2.16 GHz Intel Core Duo with 2 GB.",
            "",
        ]
        failed = self.failed_commands()
        if failed:
            header += ["**Commands that failed in these results** (exit code; 6: verification failed):", ""]
            header += [f"- {case}: `{command}`: exit {code}" for case, command, code in failed]
        else:
            header += ["**Commands that failed in these results:** none (every timed command exited 0)."]
        header += [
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
