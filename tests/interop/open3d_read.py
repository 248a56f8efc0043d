"""Read limen's cloud files with Open3D (a third-party reader) and report what it saw.

Usage: open3d_read.py FILE...   Prints one line per file, `n x0 y0 z0 sx sy sz`: the point
count, the first point and the sum of all coordinates, for the Rust test to compare with
its own cloud.
"""
import sys

import open3d as o3d

for path in sys.argv[1:]:
    cloud = o3d.io.read_point_cloud(path)
    pts = cloud.points
    n = len(pts)
    first = list(pts[0]) if n else []
    total = [0.0, 0.0, 0.0]
    for p in pts:
        total[0] += p[0]
        total[1] += p[1]
        total[2] += p[2]
    print(" ".join(repr(float(x)) for x in [n] + first + total))
