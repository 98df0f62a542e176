"""Coat an upstream scene from Python and save a figure.

The `vehicles` scene (two wheeled vehicles, a mass-interaction model) is
stepped here; its masses become the markers of the `loose-soil-tracks` DPCM,
which keeps their tracks. The figure shows the tracks and the wheels' paths.

    python examples/python/coat_upstream.py [--small] [--out tracks.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import phyxel

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--small", action="store_true", help="a quick run on a small grid (CI)")
ap.add_argument("--out", default="tracks.png")
a = ap.parse_args()

scene = phyxel.upstream.Scene("vehicles")
model = phyxel.Model.preset(scene.pairing)
if a.small:
    model = model.resized(96, 96)
sim = phyxel.Simulation(model, backend="cpu")
seconds = 1.0 if a.small else 4.0
paths = []
while sim.time < seconds:
    scene.advance_to(sim.time)  # the scene at the simulation's time
    m = scene.markers()
    paths.append(m[:, 1:3].copy())
    sim.step(10, markers=m)  # its masses press the soil for 10 steps

u = sim.deformation
w, h = sim.grid
fig, ax = plt.subplots(figsize=(6, 6))
ext = model.check()["pitch"][0] * w
ax.imshow(u, origin="lower", cmap="magma", extent=[0, ext, 0, ext * h / w])
for p in paths[:: max(1, len(paths) // 60)]:
    ax.plot(p[:, 0], p[:, 1], ".", color="white", ms=1)
ax.set_title(f"{model.name}: the vehicles' tracks after {sim.time:.1f} s (deepest {-u.min() * 100:.1f} cm)")
fig.savefig(a.out, dpi=100, bbox_inches="tight")
print(f"wrote {a.out}: {sim}")
