"""A parameter sweep: ground stiffness × marker radius, one imprint each,
written as a grid of pictures (the kind of data set phyxel makes for
learning terrains and imprints).

    python examples/python/sweep.py [--small] [--out sweep.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import phyxel

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--small", action="store_true", help="a quick run on a small grid (CI)")
ap.add_argument("--out", default="sweep.png")
a = ap.parse_args()

n = 48 if a.small else 128
base = phyxel.Model.preset("fossil-soft").resized(n, n)
pitch = base.check()["pitch"][0]
stiffness = [5e3, 2e4, 8e4]
radii = [3 * pitch, 6 * pitch, 9 * pitch]
fig, axes = plt.subplots(len(stiffness), len(radii), figsize=(9, 9))
for r, k0 in enumerate(stiffness):
    for c, radius in enumerate(radii):
        sim = phyxel.Simulation(base, backend="cpu")
        sim.set("ground.stiffness", k0)
        rest = float(sim.heights[n // 2, n // 2])
        centre = pitch * n / 2
        # one marker (a structured array: its own radius), pressed 2 pitches deep
        m = np.array([(1, centre, centre, rest + radius - 2 * pitch, radius)],
                     dtype=[("id", "u4"), ("x", "f8"), ("y", "f8"), ("z", "f8"), ("radius", "f8")])
        sim.step(300, markers=m)
        sim.step(300, markers=np.zeros((0, 3)))  # lifted: what stays is the print
        u = sim.deformation
        ax = axes[r, c]
        ax.imshow(u, origin="lower", cmap="pink", vmin=-2 * pitch, vmax=0)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"K0 {k0:.0f} N/m, R {radius:.2f}: {-u.min() / pitch:.2f} pitch deep", fontsize=8)
fig.savefig(a.out, dpi=90, bbox_inches="tight")
print(f"wrote {a.out}")
