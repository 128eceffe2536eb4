#!/usr/bin/python3
"""Plots a `vinsm eval --json` result: top view (x-y), height over time, errors over time.

Usage: /usr/bin/python3 scripts/plot_trajectory.py EVAL.json OUT.png

Needs Debian's python3-matplotlib (run it with /usr/bin/python3). Uses the non-interactive Agg
backend, so it works without a display.
"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)


def column(rows, k):
    return [r[k] for r in rows]


def break_gaps(t, *series):
    """Inserts NaN where consecutive stamps are far apart, so association gaps are not bridged
    by straight lines."""
    if len(t) < 3:
        return (t,) + series
    steps = sorted(b - a for a, b in zip(t, t[1:]))
    limit = 5.0 * max(steps[len(steps) // 2], 1e-9)
    out = [[t[0]]] + [[s[0]] for s in series]
    for k in range(1, len(t)):
        if t[k] - t[k - 1] > limit:
            for o in out:
                o.append(float("nan"))
        out[0].append(t[k])
        for o, s in zip(out[1:], series):
            o.append(s[k])
    return tuple(out)


def main(argv):
    if len(argv) != 3:
        sys.stderr.write("usage: plot_trajectory.py EVAL.json OUT.png\n")
        return 2
    json_path, png_path = argv[1], argv[2]
    try:
        with open(json_path, encoding="utf-8") as f:
            result = json.load(f)
        poses = result["poses"]
        t, ref, est, ape = poses["t"], poses["ref_xyz"], poses["est_xyz"], poses["ape"]
    except (OSError, ValueError, KeyError) as e:
        sys.stderr.write(f"plot_trajectory.py: {json_path}: cannot read eval JSON ({e})\n")
        return 1
    if not t:
        sys.stderr.write(f"plot_trajectory.py: {json_path}: no poses to plot\n")
        return 1
    t0 = t[0]
    rel_t, ref_x, ref_y, ref_z, est_x, est_y, est_z, ape = break_gaps(
        [s - t0 for s in t], column(ref, 0), column(ref, 1), column(ref, 2), column(est, 0),
        column(est, 1), column(est, 2), ape)
    align = result.get("alignment", {}).get("type", "?")
    stats = result.get("ape", {})

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.2))
    top, height, error = axes

    # A wide light reference under a thin estimate: both stay visible where they coincide.
    top.plot(ref_x, ref_y, "-", color="0.7", lw=3.5, label="reference")
    top.plot(est_x, est_y, "-", color="tab:blue", lw=1.0,
             label=f"estimate ({align} aligned)")
    top.plot(ref[0][0], ref[0][1], "o", color="0.3", ms=5, label="start")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("top view")
    top.grid(True, alpha=0.3)
    top.legend(loc="best", fontsize=8)

    height.plot(rel_t, ref_z, "-", color="0.7", lw=3.5, label="reference")
    height.plot(rel_t, est_z, "-", color="tab:blue", lw=1.0, label="estimate")
    height.set_xlabel("t - t0 [s]")
    height.set_ylabel("z [m]")
    height.set_title("height")
    height.grid(True, alpha=0.3)
    height.legend(loc="best", fontsize=8)

    error.plot(rel_t, ape, "-", color="tab:red", lw=1.0, label="APE (translation)")
    if "rmse" in stats and stats["rmse"] is not None:
        error.axhline(stats["rmse"], color="tab:red", ls="--", lw=0.8,
                      label=f"APE rmse {stats['rmse']:.4f} m")
    rpe_pairs = result.get("rpe_pairs", {})
    if rpe_pairs.get("t"):
        rpe = result.get("rpe", {})
        error.plot([s - t0 for s in rpe_pairs["t"]], rpe_pairs["trans"], ".", color="tab:green",
                   ms=4, label=f"RPE trans (delta {rpe.get('delta')} {rpe.get('unit')})")
    error.set_xlabel("t - t0 [s]")
    error.set_ylabel("error [m]")
    error.set_title("errors")
    error.grid(True, alpha=0.3)
    error.legend(loc="best", fontsize=8)

    fig.tight_layout()
    try:
        fig.savefig(png_path, dpi=110)
    except OSError as e:
        sys.stderr.write(f"plot_trajectory.py: cannot write {png_path} ({e})\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
