"""limen from Python in one page: sample the youBot's joint-limit boundary, plot one
limit surface, run a scripted session into a limit and plot its force.

    python python/examples/quickstart.py [OUT_DIR]

writes OUT_DIR/surface.png and OUT_DIR/force.png (default: the current folder).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files, no window
import matplotlib.pyplot as plt
import numpy as np

import limen

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)

arm = limen.Arm.youbot()
cloud = arm.sample(0.005)  # w = 5 mm
print(f"{len(cloud)} samples on {len(cloud.labels_table)} surfaces")

# One surface: the samples labelled A2max, in the arm's base frame.
code = next(c for c, label in cloud.labels_table.items() if label == "A2max")
p = cloud.positions[cloud.labels == code]
ax = plt.figure(figsize=(6, 5)).add_subplot(projection="3d")
ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1)
ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="youBot: the A2max surface")
plt.savefig(out / "surface.png", dpi=120)

# A scripted session: the stylus (device frame) rests, then pushes 8 cm toward the robot,
# through the boundary; one row per 1 ms tick.
t = np.arange(3000) * 1e-3
path = np.zeros((len(t), 3))
path[:, 2] = -0.08 * np.clip((t - 0.5) / 2.0, 0.0, 1.0)
ticks = limen.simulate(arm, path, cloud)
force = np.linalg.norm(np.stack([ticks["force_x"], ticks["force_y"], ticks["force_z"]]), axis=0)
plt.figure(figsize=(7, 3))
plt.plot(ticks["t_s"], force)
plt.xlabel("t (s)")
plt.ylabel("force (N)")
plt.title("pushing into the boundary: the force the operator feels")
plt.tight_layout()
plt.savefig(out / "force.png", dpi=120)
first = ticks["state"].index("contact")
print(f"contact from t = {ticks['t_s'][first]:.3f} s, peak force {force.max():.2f} N, active {ticks['active'][-1]}")
