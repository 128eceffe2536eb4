#!/usr/bin/python3
"""The end of scripts/demo.sh: prints the demo's result table and writes its plots.

Usage: /usr/bin/python3 scripts/plot_demo.py DATASET_DIR RUN_DIR

Reads RUN_DIR/eval.json (`vinsm eval --json`), RUN_DIR/summary.json and RUN_DIR/frames.csv
(`vinsm run`), and DATASET_DIR/mav0/imu0/data.csv for the data duration. Prints ATE, RPE, the
frames per camera and the real-time factor; writes RUN_DIR/trajectory.png (top view, height,
errors over time: plot_trajectory.py) and RUN_DIR/frames.png (feature allocation per camera over
time: plot_frames.py). Needs Debian's python3-matplotlib (/usr/bin/python3).
"""

import json
import os
import sys

import plot_frames
import plot_trajectory


def data_duration_s(dataset_dir):
    """Last minus first IMU stamp of the dataset (s)."""
    path = os.path.join(dataset_dir, "mav0", "imu0", "data.csv")
    with open(path, encoding="utf-8") as f:
        stamps = [line.split(",", 1)[0] for line in f if line.strip() and line[0] != "#"]
    if len(stamps) < 2:
        raise ValueError(f"{path}: fewer than two IMU samples")
    return (int(stamps[-1]) - int(stamps[0])) * 1e-9


def print_table(ev, summary, duration_s):
    ape = ev["ape"]
    rpe = ev["rpe"]
    align = ev["alignment"]["type"]
    wall_s = summary["wall_s"]
    print(f"{'ATE (APE rmse, ' + align + '-aligned)':<36}{ape['rmse']:>9.4f} m"
          f"   (max {ape['max']:.4f} m, {ape['pairs']} poses)")
    print(f"{'RPE (translation rmse, delta ' + str(rpe['delta']) + ' ' + rpe['unit'] + ')':<36}"
          f"{rpe['trans']['rmse']:>9.4f} m   ({rpe['trans']['pairs']} pairs; rotation "
          f"{rpe['rot_deg']['rmse']:.3f} deg)")
    print(f"{'real-time factor (data / wall)':<36}{duration_s / wall_s:>9.2f} x   "
          f"({duration_s:.1f} s of data in {wall_s:.1f} s, sequential mode)")
    print()
    print(f"{'camera':<10}{'received':>10}{'forwarded':>11}{'dropped':>9}{'mean features':>15}")
    for name, cam in summary["cameras"].items():
        print(f"{name:<10}{cam['frames_received']:>10}{cam['frames_forwarded']:>11}"
              f"{cam['frames_dropped']:>9}{cam['mean_features']:>15.1f}")


def main(argv):
    if len(argv) != 3:
        sys.stderr.write("usage: plot_demo.py DATASET_DIR RUN_DIR\n")
        return 2
    dataset_dir, run_dir = argv[1], argv[2]
    try:
        with open(os.path.join(run_dir, "eval.json"), encoding="utf-8") as f:
            ev = json.load(f)
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as f:
            summary = json.load(f)
        duration_s = data_duration_s(dataset_dir)
        print_table(ev, summary, duration_s)
    except (OSError, ValueError, KeyError) as e:
        sys.stderr.write(f"plot_demo.py: cannot read the run's results ({e!r})\n")
        return 1
    status = plot_trajectory.main(["plot_trajectory.py", os.path.join(run_dir, "eval.json"),
                                   os.path.join(run_dir, "trajectory.png")])
    return status or plot_frames.main(["plot_frames.py", os.path.join(run_dir, "frames.csv"),
                                       os.path.join(run_dir, "frames.png")])


if __name__ == "__main__":
    sys.exit(main(sys.argv))
