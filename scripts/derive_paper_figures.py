#!/usr/bin/env python3
"""An independent derivation of the paper's published figures (docs/paper-figures.md), in plain Python with
no compasscal code: Table 2 -> Table 3 by the closed-form least-squares line, and the maximum level heading
error of the paper's compass for each correction stage, from Tables 1 and 3 and the field (D = 2.7 deg,
I = 44.1 deg) by the equations of docs/model.md and docs/conventions.md written out again here.

Usage: scripts/derive_paper_figures.py [--check]   (--check: exit 1 unless the figures match the paper's)
"""
import csv
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
TABLE2 = os.path.join(HERE, "..", "tests", "data", "paper_table2.csv")

# The paper's Table 3 as printed: k (LSB/He), b (LSB) per axis.
TABLE3_K = (3269.025, 3164.3724, 3201.5393)
TABLE3_B = (423.2436, -480.5164, 301.2213)
# Table 1: angles (deg) between sensor axes (rows x_m, y_m, z_m) and body axes (columns x_b, y_b, z_b).
TABLE1 = ((1.6206, 89.4385, 89.7364), (91.4727, 0.0, 89.4442), (90.5271, 90.0458, 0.0))
D_DEG, I_DEG = 2.7, 44.1


def table2_rows():
    with open(TABLE2, newline="") as f:
        lines = [l for l in f if not l.startswith("#")]
    return list(csv.DictReader(lines))


def line_fit(xs, ys):
    """Ordinary least squares y = k x + b: k = Sxy / Sxx about the means, b = mean(y) - k mean(x)."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
    k = sxy / sxx
    b = my - k * mx
    resid = [y - (k * x + b) for x, y in zip(xs, ys)]
    s = math.sqrt(sum(r * r for r in resid) / (n - 2))
    return k, b, s


def level_errors():
    """Maximum |heading error| over 360 level headings (1 deg steps) per stage: raw, bias, bias+scale, all."""
    axes = []
    for row in TABLE1:
        u = [math.cos(math.radians(a)) for a in row]
        norm = math.sqrt(sum(c * c for c in u))
        axes.append([c / norm for c in u])  # a sensor axis: direction cosines, normalised
    D, I = math.radians(D_DEG), math.radians(I_DEG)
    H = (math.cos(I) * math.cos(D), math.cos(I) * math.sin(D), math.sin(I))  # north-east-down, |H| = 1
    worst = [0.0, 0.0, 0.0]
    for step in range(360):
        a = math.radians(step)  # the platform turns the body about the vertical: h_b = Rz(a)^T H
        h_b = (math.cos(a) * H[0] + math.sin(a) * H[1], -math.sin(a) * H[0] + math.cos(a) * H[1], H[2])
        raw = [TABLE3_K[i] * sum(axes[i][j] * h_b[j] for j in range(3)) + TABLE3_B[i] for i in range(3)]
        stages = (raw, [raw[i] - TABLE3_B[i] for i in range(3)],
                  [(raw[i] - TABLE3_B[i]) / TABLE3_K[i] for i in range(3)])
        truth = step - D_DEG  # magnetic heading of the body: the platform azimuth less the declination
        for s, h in enumerate(stages):
            est = math.degrees(math.atan2(-h[1], h[0]))  # heading = atan2(-h_y, h_x) at level
            err = (est - truth + 180.0) % 360.0 - 180.0
            worst[s] = max(worst[s], abs(err))
    return worst


def main():
    rows = table2_rows()
    ok = True
    print("Table 2 -> Table 3 (closed-form least squares):")
    for i, axis in enumerate("xyz"):
        xs = [float(r["true_" + axis]) for r in rows]
        ys = [float(r["out_" + axis]) for r in rows]
        k, b, s = line_fit(xs, ys)
        match = round(k, 4) == round(TABLE3_K[i], 4) and round(b, 4) == round(TABLE3_B[i], 4)
        ok = ok and match
        print(f"  {axis}_m: k = {k:.4f} LSB/He, b = {b:.4f} LSB, residual std {s:.2f} LSB"
              f"  (Table 3: {TABLE3_K[i]}, {TABLE3_B[i]}){'' if match else '  MISMATCH'}")
    raw, bias, scale = level_errors()
    print("Level heading error of the paper's compass, max over 360 headings (deg):")
    print(f"  raw {raw:.2f}, bias removed {bias:.2f}, bias and scale {scale:.2f}")
    # The paper's Fig. 5 shows about 17.7, 2.4 and 2.0 deg.
    ok = ok and abs(raw - 17.7) < 0.15 and abs(bias - 2.4) < 0.1 and abs(scale - 2.0) < 0.1
    if "--check" in sys.argv and not ok:
        print("the derivation does not reproduce the published figures")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
