#!/usr/bin/python3
"""Tiles frames of every camera folder of a simulated (or any ASL/EuRoC) dataset into one PNG.

    scripts/contact_sheet.py DATASET_DIR OUT.png [--frames N] [--title TEXT] [--width PX]

One row per image folder under DATASET_DIR/mav0 (camN, depthN), N frames evenly spread over the
run, each labelled with its time since the first frame and, when DATASET_DIR/events.csv says
so, the camera's fault state. Needs only Debian's python3-matplotlib and python3-numpy.
"""

import argparse
import csv
import io
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)


def read_list(folder):
    rows = []
    with open(os.path.join(folder, "data.csv"), newline="") as f:
        for row in csv.reader(f):
            if not row or row[0].startswith("#"):
                continue
            rows.append((int(row[0]), row[1].strip()))
    return rows


def module_folders(dataset):
    """Image folder -> module id and kind, from rig.yaml when present (best effort)."""
    names = {}
    rig = os.path.join(dataset, "rig.yaml")
    if not os.path.exists(rig):
        return names
    current = None
    for line in open(rig):
        s = line.strip()
        value = s.split(":", 1)[1].strip().strip('"\'') if ":" in s else ""
        if s.startswith("- id:") or s.startswith("id:"):
            current = value
        for key in ("folder:", "folder_right:", "depth_folder:"):
            if s.startswith(key) and current:
                kind = {"folder:": "", "folder_right:": " right", "depth_folder:": " depth"}[key]
                names[value] = f"{current}{kind} ({value})"
    return names


def read_events(dataset):
    path = os.path.join(dataset, "events.csv")
    events = []
    if os.path.exists(path):
        with open(path, newline="") as f:
            for row in csv.reader(f):
                if row and not row[0].startswith("#") and row[2] != "drop":
                    events.append((int(row[0]), row[1], row[2]))
    return events


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("out")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--title", default="")
    ap.add_argument("--width", type=float, default=900, help="sheet width in pixels")
    args = ap.parse_args()

    mav0 = os.path.join(args.dataset, "mav0")
    folders = sorted(
        d for d in os.listdir(mav0)
        if os.path.exists(os.path.join(mav0, d, "data.csv")) and os.path.isdir(
            os.path.join(mav0, d, "data")))
    if not folders:
        sys.exit(f"{mav0}: no image folders")
    lists = {d: read_list(os.path.join(mav0, d)) for d in folders}
    t0 = min(rows[0][0] for rows in lists.values() if rows)
    t1 = max(rows[-1][0] for rows in lists.values() if rows)
    names = module_folders(args.dataset)
    events = read_events(args.dataset)

    imu_csv = os.path.join(mav0, "imu0", "data.csv")
    if os.path.exists(imu_csv):  # the run starts with the IMU: event times are relative to it
        with open(imu_csv) as f:
            first = next((line for line in f if line.strip() and not line.startswith("#")), None)
        if first:
            t0 = int(first.split(",")[0])
    # Evenly spread columns, plus one shortly after each scripted fault so every fault is seen.
    n = args.frames
    targets = [t0 + (t1 - t0) * (k + 0.5) / n for k in range(n)]
    targets += [et + int(0.5e9) for et, _, _ in events if et + 0.5e9 <= t1]
    targets = sorted(targets)
    n = len(targets)
    dpi = 100
    fig, axes = plt.subplots(len(folders), n, squeeze=False,
                             figsize=(args.width / dpi, args.width / dpi * len(folders) / n * 1.0),
                             dpi=dpi)
    for r, d in enumerate(folders):
        rows = lists[d]
        label = names.get(d, d)
        module = label.split(" ")[0]
        for c, target in enumerate(targets):
            ax = axes[r][c]
            ax.set_xticks([])
            ax.set_yticks([])
            if not rows:
                continue
            t, name = min(rows, key=lambda row: abs(row[0] - target))
            if abs(t - target) > 0.3e9:  # nothing near this time: unplugged (or not running)
                ax.set_facecolor("white")
                ax.text(0.5, 0.5, "no frames", ha="center", va="center", fontsize=7,
                        transform=ax.transAxes)
                ax.set_title(f"{(target - t0) * 1e-9:.1f} s", fontsize=7)
                if c == 0:
                    ax.set_ylabel(label, fontsize=8)
                continue
            img = mpimg.imread(os.path.join(mav0, d, "data", name))
            # matplotlib reads every PNG as floats in [0, 1].
            if "depth" in label or d.startswith("depth"):
                valid = img[img > 0]
                lo, hi = (float(valid.min()), float(valid.max())) if valid.size else (0.0, 1.0)
                ax.imshow(np.where(img > 0, img, np.nan), cmap="viridis", vmin=lo,
                          vmax=max(hi, lo + 1e-6))
            else:
                ax.imshow(img, cmap="gray", vmin=0.0, vmax=1.0)
            covered = False
            for et, cam, ev in events:
                if cam == module and et <= t and ev in ("cover", "uncover"):
                    covered = ev == "cover"
            note = " covered" if covered else ""
            ax.set_title(f"{(t - t0) * 1e-9:.1f} s{note}", fontsize=7)
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    if args.title:
        fig.suptitle(args.title, fontsize=10)
    fig.tight_layout()
    # A 64-colour palette keeps the sheet small enough to commit.
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png")
    buf.seek(0)
    Image.open(buf).convert("RGB").quantize(colors=64).save(args.out, optimize=True)
    print(f"{args.out}: {len(folders)} folders x {n} frames")


if __name__ == "__main__":
    main()
