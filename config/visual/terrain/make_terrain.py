#!/usr/bin/env python3
"""Writes rolling.csv, the shipped terrain (docs/visual.md): a 65 x 65 grid of heights in -1 … 1
(scaled by the manifest's terrain.height_m), row 0 at the extent's y_min, column 0 at x_min.
Gentle rolling hills: a few long sine waves. Run: python3 config/visual/terrain/make_terrain.py"""
import math, os

N = 65
HERE = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(HERE, "rolling.csv"), "w") as f:
    f.write("# drivesim terrain heightmap: 65 x 65, row 0 at y_min, column 0 at x_min; x scale"
            " terrain.height_m\n")
    for j in range(N):
        v = j / (N - 1)
        row = []
        for i in range(N):
            u = i / (N - 1)
            h = (0.5 * math.sin(2 * math.pi * (2.0 * u + 0.3)) * math.cos(2 * math.pi * (1.5 * v))
                 + 0.3 * math.sin(2 * math.pi * (3.0 * v + 1.1 * u))
                 + 0.2 * math.cos(2 * math.pi * (5.0 * u - 4.0 * v)))
            row.append("%.4f" % max(-1.0, min(1.0, h)))
        f.write(",".join(row) + "\n")
