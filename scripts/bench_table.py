#!/usr/bin/python3
"""Markdown tables of scripts/benchmark.sh's runs (docs/BENCHMARKS.md, "Reproducing").

Reads WORK/meta_<stage>.txt and WORK/manifest_<stage>.tsv of every stage run so far, each run's
summary.json (vinsm run) and eval.json (vinsm eval), and writes one markdown block for the
table1, euroc and timing stages and one for the init stage. With --doc it also replaces the text
between <!-- bench:begin --> and <!-- bench:end --> (and between <!-- bench-init:begin --> and
<!-- bench-init:end -->) in that file, each only when its stages have results.

A run FAILS (the paper's "x") when it did not initialize, reset at least once, has no evaluated
pose, covers less than MIN_COVERAGE of the ground-truth time span (late initialization), or has
an ATE above MAX_ATE_M. Cells give mean +- sample standard deviation over the runs that did not
fail, and the failure count.

Standard library only.
"""

import argparse
import csv
import json
import math
import os
import re
import sys

MAX_ATE_M = 1.0
# Issue 19: a run that initializes late has not done the job; below 90 % of the ground-truth time
# span it fails (Table I used 0.5 until then).
MIN_COVERAGE = 0.9
STAGES = ("table1", "euroc", "timing", "init")
BEGIN = "<!-- bench:begin -->"
END = "<!-- bench:end -->"
# The init stage (issue 19) has its own block, so that either can be re-measured alone.
INIT_BEGIN = "<!-- bench-init:begin -->"
INIT_END = "<!-- bench-init:end -->"


def read_meta(path):
    meta = {}
    with open(path) as f:
        for line in f:
            key, _, value = line.rstrip("\n").partition("=")
            meta[key] = value
    return meta


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def stamp_span(path, euroc):
    """First and last stamp (s) of a TUM file or an EuRoC ground-truth CSV; None if empty."""
    first = last = None
    try:
        with open(path) as f:
            for line in f:
                if not line.strip() or line[0] in "#t":
                    continue
                field = line.split("," if euroc else None, 1)[0]
                t = float(field) * (1e-9 if euroc else 1.0)
                first = t if first is None else first
                last = t
    except (OSError, ValueError):
        return None
    return None if first is None else (first, last)


def tum_positions(path):
    """Positions (x, y, z) of a TUM file, in file order."""
    out = []
    with open(path) as f:
        for line in f:
            if not line.strip() or line[0] == "#":
                continue
            out.append([float(x) for x in line.split()[1:4]])
    return out


def path_length(gt_csv):
    total = 0.0
    prev = None
    with open(gt_csv) as f:
        for line in f:
            if not line.strip() or line[0] == "#":
                continue
            p = [float(x) for x in line.split(",")[1:4]]
            if prev is not None:
                total += math.dist(p, prev)
            prev = p
    return total


class Run:
    """One manifest row with its results and failure verdict."""

    def __init__(self, row):
        self.group = row["group"]
        self.scenario = row["scenario"]
        self.seed = row["seed"]
        self.variant = row["variant"]
        self.dataset = row["dataset"]
        self.out = row["out"]
        self.wall_s = float(row["wall_s"])
        self.exit = int(row["exit"])
        self.summary = load_json(os.path.join(self.out, "summary.json"))
        self.eval = load_json(os.path.join(self.out, "eval.json"))
        self.ate = self.rpe = self.coverage = None
        if self.eval:
            self.ate = self.eval["ape"]["rmse"]
            self.rpe = self.eval["rpe"]["trans"]["rmse"] if self.eval["rpe"]["pairs"] else None
        self.failure = self._failure()

    def _failure(self):
        s = self.summary
        if s is None:
            return f"crashed (exit {self.exit}, see {self.out}/run.log)"
        if s["initializations"] == 0:
            return "never initialized"
        if s["resets"] > 0:
            return f"{s['resets']} reset(s)"
        if self.eval is None or self.ate is None:
            return "no evaluated pose"
        gt = stamp_span(os.path.join(self.dataset, "mav0/state_groundtruth_estimate0/data.csv"),
                        True)
        est = stamp_span(os.path.join(self.out, "trajectory.tum"), False)
        if gt and est and gt[1] > gt[0]:
            coverage = self.coverage = (est[1] - est[0]) / (gt[1] - gt[0])
            if coverage < MIN_COVERAGE:
                span = gt[1] - gt[0]
                return (f"poses cover {100 * coverage:.0f} % of the flight (from "
                        f"{est[0] - gt[0]:.1f} s to {est[1] - gt[0]:.1f} s of {span:.1f} s)")
        if self.ate > MAX_ATE_M:
            return f"diverged (ATE {self.ate:.2f} m)"
        return None

    def label(self):
        return f"{self.scenario} {self.variant} seed {self.seed}"


def mean_std(values):
    if not values:
        return None, None
    m = sum(values) / len(values)
    if len(values) < 2:
        return m, None
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1))


def cell(runs, metric, digits=3):
    """'mean ± std' over the runs that did not fail, with the failure count; 'x' if all failed."""
    if not runs:
        return "not run"
    ok = [getattr(r, metric) for r in runs if r.failure is None and getattr(r, metric) is not None]
    failed = sum(r.failure is not None for r in runs)
    m, s = mean_std(ok)
    if m is None:
        return f"x ({failed}/{len(runs)})" if failed else "n/a"
    text = f"{m:.{digits}f}" + (f" ± {s:.{digits}f}" if s is not None else "")
    return text + (f" (x {failed}/{len(runs)})" if failed else "")


def index(runs):
    by = {}
    for r in runs:
        by.setdefault((r.scenario, r.variant), []).append(r)
    return by


def header_lines(metas):
    first = next(iter(metas.values()))
    lines = [
        f"Machine: {first['nproc']} cores ({first['cpu']}), {first['memory']}, {first['os']}; "
        f"vinsm built {first['build']}.",
        "",
        "| stage | date | commit | command | seeds | duration | load start / end | stage wall |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, m in metas.items():
        seeds = m["euroc_seeds"] if name == "euroc" else m["seeds"]
        if name == "timing":
            seeds = seeds.split()[0]
        if name == "init":
            seeds = (f"wall_inspection {seeds}; mixed_types {seeds.split()[0]}; euroc_async "
                     f"{m['euroc_seeds'].split()[0]}")
        lines.append(
            f"| {name} | {m['date']} | `{m['commit']}` | `{m['command']}` | {seeds} | "
            f"{m['duration']} | {m['load']} / {m.get('load_end', '?')} | "
            f"{float(m.get('stage_wall_s', 'nan')):.0f} s |")
    return lines


TABLE1_SCENARIOS = ("failure_recovery", "wall_inspection", "mixed_types", "vent_pipe")
TABLE1_COLUMNS = ("multiple cameras (proposed)", "multiple, without feature allocation",
                  "front only", "top only", "down only")


def table1_rows(by, priority_off):
    rows = []
    for sc in TABLE1_SCENARIOS:
        if priority_off:
            variants = ("multi_noprio", "multi_noalloc_noprio", "front", "top", "down")
        else:
            variants = ("multi", "multi_noalloc", "front", "top", "down")
        rows.append((sc + (", priority off" if priority_off else ""),
                     [by.get((sc, v), []) for v in variants]))
    return rows


def table1(runs, meta):
    by = index(runs)
    out = []
    for metric, title in (("ate", "ATE (m, RMSE after posyaw alignment)"),
                          ("rpe", f"RPE (m, translation RMSE over {meta['rpe_delta']} m of path, "
                                  "all pairs)")):
        out += [f"**{title}**", "", "| scenario | " + " | ".join(TABLE1_COLUMNS) + " |",
                "|---" * (len(TABLE1_COLUMNS) + 1) + "|"]
        for priority_off in (False, True):
            for name, cells in table1_rows(by, priority_off):
                texts = [cell(c, metric) for c in cells]
                if priority_off:
                    texts[2:] = [t + " †" for t in texts[2:]]
                out.append(f"| {name} | " + " | ".join(texts) + " |")
        out.append("")
    out += [
        "† One camera: frame priority compares cameras, so it never drops a frame of a "
        "single camera; these cells repeat the priority-on single-camera runs.",
        "",
    ]
    return out


def not_better(runs):
    """Cells where a baseline's mean ATE is below the proposed method's (same priority)."""
    by = index(runs)
    notes = []
    for priority_off in (False, True):
        for name, cells in table1_rows(by, priority_off):
            ok = [[r.ate for r in c if r.failure is None] for c in cells]
            if not ok[0]:
                notes.append(f"{name}: the proposed configuration failed on every seed")
                continue
            proposed = sum(ok[0]) / len(ok[0])
            for col, values in zip(TABLE1_COLUMNS[1:], ok[1:]):
                if values and sum(values) / len(values) < proposed:
                    notes.append(f"{name}: {col} {sum(values) / len(values):.3f} m < proposed "
                                 f"{proposed:.3f} m ({len(values)} of its runs succeeded)")
    return notes


def euroc(runs, meta):
    by = index(runs)
    variants = ("euroc_stereo", "euroc_async", "euroc_3cam")
    seqs = sorted({r.scenario for r in runs})
    out = [
        f"ATE (m, posyaw) and RPE (m over {meta['rpe_delta']} m, all pairs), mean ± std over "
        f"seeds {meta['euroc_seeds']}; each rig with its preset's estimator.yaml, unchanged "
        "across sequences.",
        "",
        "| sequence | path | " + " | ".join(f"{v} ATE | {v} RPE" for v in variants) + " |",
        "|---" * (2 + 2 * len(variants)) + "|",
    ]
    for seq in seqs:
        any_run = next(r for r in runs if r.scenario == seq)
        length = path_length(
            os.path.join(any_run.dataset, "mav0/state_groundtruth_estimate0/data.csv"))
        texts = []
        for v in variants:
            texts += [cell(by.get((seq, v), []), "ate"), cell(by.get((seq, v), []), "rpe")]
        out.append(f"| {seq} | {length:.1f} m | " + " | ".join(texts) + " |")
    out.append("")
    return out


def fmt3(q, digits=1):
    return f"{q['mean']:.{digits}f} / {q['p95']:.{digits}f} / {q['max']:.{digits}f}"


def timing(runs):
    out = [
        "Sequential runs (`vinsm run`, deterministic, no wall-clock solver budget). Times in ms "
        "as mean / p95 / max; front end per frame of each camera; back end per frame = "
        "`solver_ms` (window update: triangulation, Ceres, outlier rejection, marginalization).",
        "",
        "| cameras | FN | front end per camera | coordinator | back end per frame | "
        "Ceres solve | iterations mean / max | marginalization | real-time factor | CPU use | "
        "peak RSS | ATE |",
        "|---" * 12 + "|",
    ]
    rt_runs = []
    for r in runs:
        kind, cams, fn = r.variant.split(":")
        if kind in ("rt", "rt-every"):
            rt_runs.append((r, kind, cams, fn))
            continue
        s = r.summary
        if s is None:
            out.append(f"| {cams} | {fn} | " + " | ".join(["crashed"] * 10) + " |")
            continue
        t = s["timing"]
        fe = "; ".join(f"{cid} {fmt3(c['frontend_ms'])}" for cid, c in s["cameras"].items())
        it = t["solver_iterations"]
        ate = f"{r.ate:.3f}" if r.ate is not None else "n/a"
        if r.failure:
            ate += f" (x: {r.failure})"
        out.append(
            f"| {cams} | {fn} | {fe} | {fmt3(t['coordinator_ms'], 3)} | {fmt3(s['solver_ms'])} | "
            f"{fmt3(t['ceres_ms'])} | {it['mean']:.1f} / {it['max']} | "
            f"{fmt3(t['marginalization_ms'])} | {t['real_time_factor']:.2f}x | "
            f"{t['cpu_use']:.2f} | {t['peak_rss_mb']:.0f} MB | {ate} |")
    out.append("")
    for r, kind, cams, fn in rt_runs:
        s = r.summary
        if kind == "rt-every":
            out.append(f"Real time, every frame solved (`--realtime --solve-every-frame`, {cams}, "
                       f"FN {fn}, data at sensor rate):")
        else:
            out.append(f"Real time (`--realtime`, {cams}, FN {fn}, data at sensor rate; frames "
                       "taken while others wait are deferred solves):")
        out.append("")
        if s is None:
            out += [f"crashed (exit {r.exit}, see {r.out}/run.log)", ""]
            continue
        t = s["timing"]
        lat = s["imu_latency_ms"]
        cams_rows = [
            f"{cid}: {c['frames_received']} tracked, {c['dropped_overload_frontend']} + "
            f"{c['dropped_overload_backend']} dropped for overload (front end + back end), "
            f"{c['frames_dropped']} by priority, front end {fmt3(c['frontend_ms'])} ms"
            for cid, c in s["cameras"].items()]
        ate = f"{r.ate:.3f} m" if r.ate is not None else "n/a"
        if r.failure:
            ate += f" (x: {r.failure})"
        out += [f"- {row}" for row in cams_rows]
        out += [
            f"- IMU-rate output latency p50 / p99 / max: {lat['all']['p50']:.3f} / "
            f"{lat['all']['p99']:.3f} / {lat['all']['max']:.3f} ms ({lat['all']['samples']} "
            f"samples); during solves p99 / max {lat['during_solve']['p99']:.3f} / "
            f"{lat['during_solve']['max']:.3f} ms; IMU thread {s['imu_thread_scheduling']}",
            f"- back end {fmt3(s['solver_ms'])} ms per frame, busy {s['backend_busy_s']:.1f} s "
            f"of {s['wall_s']:.1f} s; Ceres iterations mean {t['solver_iterations']['mean']:.1f}, "
            f"max {t['solver_iterations']['max']}; CPU use {t['cpu_use']:.2f}; peak RSS "
            f"{t['peak_rss_mb']:.0f} MB; deferred solves {s.get('deferred_solves', 0)}; "
            f"{s['poses']} camera-rate poses; ATE {ate}",
            "",
        ]
    return out


def seconds(value):
    return "-" if value is None else f"{value:.2f} s"


def initialization_cell(summary):
    """summary.json's "initialization": its path (static / dynamic) and cameras, else "-".

    Its t_s is a state time on the data's clock; the first-pose columns give the delay."""
    init = (summary or {}).get("initialization")
    if not init:
        return "-"
    if not isinstance(init, dict):
        return str(init)
    text = str(init.get("path", "?"))
    cameras = init.get("cameras")
    if cameras:
        text += " (" + ", ".join(str(c) for c in cameras) + ")"
    return text


def init_rows(runs):
    """Time to the first pose (issue 19) per run; drift where the ground truth never moves."""
    out = [
        "Times from `vinsm eval` (docs/EVALUATION.md, \"Time to the first pose\"): data start = "
        "first ground-truth stamp, motion onset = first ground-truth pose 0.05 m or 5 deg from "
        "the first one; a negative \"from onset\" is a pose before the motion. Drift at rest = "
        "largest distance of an estimated position from the first one (only where the ground "
        "truth has no onset). Initialization: summary.json's `initialization` when written.",
        "",
        "| scenario | seed | cameras | first pose from data start | motion onset | first pose "
        "from onset | coverage | ATE (posyaw) | resets | drift at rest | initialization | "
        "verdict |",
        "|---" * 12 + "|",
    ]
    for r in runs:
        start = (r.eval or {}).get("start", {})
        onset = start.get("motion_onset_s")
        drift = None
        traj = os.path.join(r.out, "trajectory.tum")
        if r.eval and onset is None and os.path.exists(traj):
            xyz = tum_positions(traj)
            drift = max(math.dist(p, xyz[0]) for p in xyz) if xyz else None
        resets = str(r.summary["resets"]) if r.summary else "-"
        cov = f"{100 * r.coverage:.0f} %" if r.coverage is not None else "-"
        ate = f"{r.ate:.3f} m" if r.ate is not None else "-"
        drift_text = f"{1000 * drift:.1f} mm" if drift is not None else "-"
        onset_text = seconds(onset) if r.eval else "-"
        if r.eval and onset is None:
            onset_text = "none (at rest)"
        out.append(
            f"| {r.scenario} | {r.seed} | {r.variant} | "
            f"{seconds(start.get('first_pose_from_start_s'))} | {onset_text} | "
            f"{seconds(start.get('first_pose_from_motion_s'))} | {cov} | {ate} | {resets} | "
            f"{drift_text} | {initialization_cell(r.summary)} | "
            f"{'x: ' + r.failure if r.failure else 'ok'} |")
    return out + [""]


def failures(runs):
    failed = [r for r in runs if r.failure]
    if not failed:
        return ["No run failed.", ""]
    return ["Failed runs:", ""] + [f"- {r.label()}: {r.failure}" for r in failed] + [""]


def run_times(runs_by_stage):
    out = ["| stage | runs | estimator + eval wall per run: mean / max | renders (cached or new) |",
           "|---|---|---|---|"]
    for stage, runs in runs_by_stage.items():
        walls = [r.wall_s for r in runs]
        renders = []
        for d in sorted({r.dataset for r in runs}):
            try:
                with open(os.path.join(d, ".render_s")) as f:
                    renders.append(float(f.read()))
            except (OSError, ValueError):
                pass
        rtext = (f"{len(renders)} datasets, {sum(renders):.0f} s when rendered "
                 f"(max {max(renders):.0f} s)") if renders else "none"
        out.append(f"| {stage} | {len(runs)} | {sum(walls) / len(walls):.1f} / {max(walls):.1f} s "
                   f"| {rtext} |")
    return out + [""]


def marker_line(doc, marker):
    """Offset of the first line of `doc` that is exactly `marker`; -1 if none."""
    found = re.search("^" + re.escape(marker) + "$", doc, re.MULTILINE)
    return found.start() if found else -1


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", required=True, help="benchmark.sh's WORK folder")
    ap.add_argument("--out", required=True, help="markdown file to write")
    ap.add_argument("--doc", help="also replace the bench:begin/end (and bench-init:begin/end) "
                    "block of this file")
    args = ap.parse_args()

    metas, runs = {}, {}
    for stage in STAGES:
        meta_path = os.path.join(args.work, f"meta_{stage}.txt")
        manifest = os.path.join(args.work, f"manifest_{stage}.tsv")
        if not (os.path.exists(meta_path) and os.path.exists(manifest)):
            continue
        metas[stage] = read_meta(meta_path)
        with open(manifest, newline="") as f:
            runs[stage] = [Run(row) for row in csv.DictReader(f, delimiter="\t")]
    if not metas:
        sys.exit(f"bench_table.py: no stage results in {args.work}")

    blocks = []  # (begin, end, text) of each block with results
    main_stages = {k: v for k, v in metas.items() if k != "init"}
    generated = "<!-- generated by scripts/benchmark.sh (scripts/bench_table.py); do not edit -->"
    rule = (f"A run fails (x) when it never initializes, resets, has no evaluated pose, covers "
            f"less than {MIN_COVERAGE:.0%} of the flight or has an ATE above {MAX_ATE_M} m")
    if main_stages:
        md = [BEGIN, generated, ""] + header_lines(main_stages)
        md += ["", f"{rule}; cells give mean ± sample std over the runs that did not fail and "
               "(x k/n) the failed ones.", ""]
        if "table1" in runs:
            md += ["### Accuracy on the paper's scenarios", ""]
            md += table1(runs["table1"], metas["table1"])
            notes = not_better(runs["table1"])
            md += ["Where a baseline's mean ATE is below the proposed configuration's:", ""]
            md += [f"- {n}" for n in notes] if notes else ["- nowhere"]
            md += [""] + failures(runs["table1"])
        if "euroc" in runs:
            md += ["### Real motion (EuRoC IMU and ground truth, rendered images)", ""]
            md += euroc(runs["euroc"], metas["euroc"]) + failures(runs["euroc"])
        if "timing" in runs:
            md += ["### Timing and resources (timing_3cam, 640x480, 20 Hz per camera)", ""]
            md += timing(runs["timing"])
        md += ["### Run times of this benchmark", ""]
        md += run_times({k: runs[k] for k in main_stages}) + [END]
        blocks.append((BEGIN, END, "\n".join(md)))
    if "init" in runs:
        md = [INIT_BEGIN, generated, ""] + header_lines({"init": metas["init"]})
        md += ["", f"{rule} (the verdict column).", ""]
        md += init_rows(runs["init"])
        md += run_times({"init": runs["init"]}) + [INIT_END]
        blocks.append((INIT_BEGIN, INIT_END, "\n".join(md)))
    with open(args.out, "w") as f:
        f.write("\n\n".join(text for _, _, text in blocks) + "\n")

    if args.doc:
        with open(args.doc) as f:
            doc = f.read()
        for begin_mark, end_mark, text in blocks:
            # Markers count only on a line of their own, so prose may name them.
            begin = marker_line(doc, begin_mark)
            end = marker_line(doc, end_mark)
            if begin < 0 or end < begin:
                sys.exit(f"bench_table.py: {args.doc} has no {begin_mark} ... {end_mark} block; "
                         f"paste {args.out} by hand")
            doc = doc[:begin] + text + doc[end + len(end_mark):]
        with open(args.doc, "w") as f:
            f.write(doc)


if __name__ == "__main__":
    main()
