# %% [markdown]
# # phyxel in a notebook: from a preset to a figure, a live output and files
#
# A notebook-style script (cells marked `# %%`, as Jupyter, VS Code and
# Spyder read them; `jupytext --to ipynb` makes a notebook of it), and a
# plain script CI runs:
#
#     python examples/python/notebook.py [--small] [--out DIR]
#
# It opens a preset, steps it with a progress bar, plots the coat with world
# coordinates, listens to its own live OSC output, and writes the heights
# as `.npy` and a picture as `.png`. (Sound and meshes come with the issues
# that bring them.)

# %%
import argparse
import pathlib
import socket
import struct

import matplotlib

matplotlib.use("Agg")  # in Jupyter, leave this out: the figure shows inline
import matplotlib.pyplot as plt
import numpy as np

import phyxel

ap = argparse.ArgumentParser(description="phyxel from preset to plot, live output and files")
ap.add_argument("--small", action="store_true", help="a quick run on a small grid (CI)")
ap.add_argument("--out", default="notebook-out", help="where the files go")
a, _ = ap.parse_known_args()  # (a notebook's kernel passes arguments of its own)
out = pathlib.Path(a.out)
out.mkdir(parents=True, exist_ok=True)
print(f"phyxel {phyxel.__version__}")

# %% [markdown]
# ## A preset, stepped
# `loose-soil-tracks` moves by itself: its own scripted markers run unless
# others are given. `progress=True` draws tqdm's bar where tqdm is installed
# (a widget in a notebook), else a line of text now and then.

# %%
n = 96 if a.small else 256
model = phyxel.Model.preset("loose-soil-tracks").resized(n, n)
sim = phyxel.Simulation(model, backend="cpu")
sim.step(1000 if a.small else 3000, progress=True)
sim  # in a notebook, the last line of a cell shows the coat (Simulation._repr_png_)

# %% [markdown]
# ## The coat as a figure, in world units
# `model.extent` is what `imshow` takes, `model.x` and `model.y` the
# phyxels' centres; `sim.auto_range` is the range every front end uses.

# %%
r = sim.auto_range or float(abs(sim.deformation).max())
fig, (ax, side) = plt.subplots(1, 2, figsize=(10, 4.5), gridspec_kw={"width_ratios": [3, 2]})
im = ax.imshow(sim.deformation, extent=model.extent, origin="lower", cmap="RdBu_r", vmin=-r, vmax=r)
ax.set(xlabel="x (m)", ylabel="y (m)", title=f"{model.name}: u = z − L0 at t = {sim.time:.2f} s")
fig.colorbar(im, ax=ax, label="m")
row = int(abs(sim.deformation).max(axis=1).argmax())  # the row through the deepest track
side.plot(model.x, sim.deformation[row], lw=1)
side.set(xlabel="x (m)", ylabel="u (m)", title=f"the row at y = {model.y[row]:.3f} m")
fig.tight_layout()
fig.savefig(out / "coat.png", dpi=100)

# %% [markdown]
# ## A live output, heard from here
# The session sends OSC bundles of the markers' reactions (and, with
# `heights=`, the field downsampled) to another program while it runs. Here
# that program is this notebook: a socket on loopback.

# %%
rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
rx.bind(("127.0.0.1", 0))
rx.settimeout(5.0)
addr = f"127.0.0.1:{rx.getsockname()[1]}"
k = sim.add_output("osc", addr, rate=60.0, heights=(16, 16))
sim.step(200)
packet, _ = rx.recvfrom(65536)
print(f"an OSC packet of {len(packet)} bytes: {packet[:16]!r}…")
print(sim.outputs()[k])
sim.remove_output(k)

# %% [markdown]
# ## Files another tool opens
# The heights as NumPy's `.npy` (float32, row 0 the southmost) and the
# picture every front end draws.

# %%
np.save(out / "heights.npy", sim.heights.copy())
png = sim._repr_png_()
if png is not None:
    (out / "coat-render.png").write_bytes(png)
print(f"wrote {', '.join(sorted(p.name for p in out.iterdir()))} in {out}")

# %% [markdown]
# ## Done: the ports and the shared memory go with `close()`
# (or a `with phyxel.Simulation(...) as sim:` block).

# %%
sim.close()
rx.close()
