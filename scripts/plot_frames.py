#!/usr/bin/python3
"""Plots the coordinator's per-camera feature allocation over a run (`vinsm run`'s frames.csv).

Usage: /usr/bin/python3 scripts/plot_frames.py FRAMES.csv OUT.png

Three panels sharing the time axis: the feature budget fn_i the coordinator allotted to each
camera's frames (paper eq. 1; the budgets of all cameras sum to total_features), the features
each camera tracked from its previous frame (tfn_i, what the allocation follows), and every
frame's decision (insert, attach, drop by frame priority). Needs Debian's python3-matplotlib
(run it with /usr/bin/python3); uses the Agg backend, so no display is needed.
"""

import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

COLUMNS = ["t_s", "module", "budget", "tracked", "features", "decision"]
DECISION_STYLE = {"insert": ("|", 9), "attach": ("o", 4), "drop": ("x", 5)}


def read_frames(path):
    """Rows of frames.csv grouped by module, in file order: {module: {column: [values]}}."""
    modules = {}
    with open(path, encoding="utf-8", newline="") as f:
        header = f.readline().lstrip("#").strip().split(",")
        if header != COLUMNS:
            raise ValueError(f"expected the columns {','.join(COLUMNS)}, got {','.join(header)}")
        for line_no, row in enumerate(csv.reader(f), start=2):
            if len(row) != len(COLUMNS):
                raise ValueError(f"line {line_no}: expected {len(COLUMNS)} fields, got {len(row)}")
            m = modules.setdefault(row[1], {k: [] for k in COLUMNS})
            m["t_s"].append(float(row[0]))
            for k, v in zip(COLUMNS[2:5], row[2:5]):
                m[k].append(int(v))
            m["decision"].append(row[5])
    return modules


def plot(modules, png_path):
    t0 = min(m["t_s"][0] for m in modules.values())
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, (budget_ax, tracked_ax, decision_ax) = plt.subplots(
        3, 1, sharex=True, figsize=(12, 8.5), gridspec_kw={"height_ratios": [3, 3, 1.4]})
    for k, (name, m) in enumerate(modules.items()):
        color = colors[k % len(colors)]
        t = [s - t0 for s in m["t_s"]]
        n = len(t)
        dropped = m["decision"].count("drop")
        budget_ax.step(t, m["budget"], where="post", color=color, lw=1.0,
                       label=f"{name}: mean {sum(m['budget']) / n:.0f}")
        tracked_ax.plot(t, m["tracked"], "-", color=color, lw=1.0,
                        label=f"{name}: mean {sum(m['tracked']) / n:.0f}")
        for decision, (marker, size) in DECISION_STYLE.items():
            ts = [s for s, d in zip(t, m["decision"]) if d == decision]
            if ts:
                decision_ax.plot(ts, [k] * len(ts), marker, color=color, ms=size, mew=0.8,
                                 ls="none")
        decision_ax.annotate(f"{n} frames, {n - dropped} forwarded", (1.0, k),
                             xycoords=("axes fraction", "data"), xytext=(6, 0),
                             textcoords="offset points", va="center", fontsize=8)
    budget_ax.set_ylabel("budget fn_i [features]")
    budget_ax.set_title("feature allocation per camera (coordinator, eq. 1)")
    tracked_ax.set_ylabel("tracked tfn_i [features]")
    tracked_ax.set_title("features tracked from the camera's previous frame")
    names = list(modules)
    decision_ax.set_yticks(range(len(names)))
    decision_ax.set_yticklabels(names)
    decision_ax.set_ylim(-0.6, len(names) - 0.4)
    decision_ax.set_title("frame decisions:  | insert   o attach   x drop (frame priority)",
                          fontsize=9)
    decision_ax.set_xlabel("t - t0 [s]")
    for ax in (budget_ax, tracked_ax):
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower center", fontsize=8, ncol=len(names))
    decision_ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)


def main(argv):
    if len(argv) != 3:
        sys.stderr.write("usage: plot_frames.py FRAMES.csv OUT.png\n")
        return 2
    csv_path, png_path = argv[1], argv[2]
    try:
        modules = read_frames(csv_path)
    except (OSError, ValueError) as e:
        sys.stderr.write(f"plot_frames.py: {csv_path}: cannot read ({e})\n")
        return 1
    if not modules:
        sys.stderr.write(f"plot_frames.py: {csv_path}: no frames to plot\n")
        return 1
    try:
        plot(modules, png_path)
    except OSError as e:
        sys.stderr.write(f"plot_frames.py: cannot write {png_path} ({e})\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
