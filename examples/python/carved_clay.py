"""Carve clay and look at it as a mesh: the clay block of data/volumes
(a plastic volume of free phyxels) ploughed by its tool, its surface at
density ½ taken as vertices and faces (`Volume.mesh`) and drawn with
matplotlib, beside the GPU's own picture of it (`Volume.render`) when an
adapter is there (docs/model.md#the-material-and-its-surface).

    python examples/python/carved_clay.py --out clay.png
"""

import argparse
import pathlib

import numpy as np

import phyxel

CLAY = pathlib.Path(__file__).resolve().parents[2] / "data" / "volumes" / "clay-block.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="carved-clay.png", help="the picture")
    ap.add_argument("--steps", type=int, default=1500, help="steps of 1 ms: the tool moves 0.2 m a second")
    ap.add_argument("--small", action="store_true", help="a short run (CI)")
    a = ap.parse_args()
    steps = 300 if a.small else a.steps

    sim = phyxel.Simulation(phyxel.Model.from_toml(str(CLAY)), backend="cpu")
    sim.step(steps, progress=not a.small)
    vertices, faces, normals = sim.mesh()
    print(f"{sim}: the surface has {len(vertices)} vertices and {len(faces)} triangles")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 4.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    # cut open along the tunnel: the triangles of the block's south half, seen from the north
    south = vertices[faces].mean(axis=1)[:, 1] < 0.16
    light = np.clip(normals[faces[south]].mean(axis=1) @ np.array([-0.4, -0.6, 0.7]), 0.1, 1.0)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(vertices[faces[south]], facecolors=plt.cm.copper(light), linewidths=0))
    ax.set_xlim(vertices[:, 0].min(), vertices[:, 0].max())
    ax.set_ylim(vertices[:, 1].min(), vertices[:, 1].max())
    ax.set_zlim(vertices[:, 2].min(), vertices[:, 2].max())
    ax.set_box_aspect(np.ptp(vertices, axis=0))
    ax.view_init(elev=25, azim=110)  # from the north, into the cut
    ax.set_title(f"Volume.mesh(): the south half, at {sim.time:.2f} s")
    ax.set_axis_off()
    try:
        picture = sim.render("slice", size=(480, 320), range=0.02, slice=("y", 0.5))
        ax2 = fig.add_subplot(1, 2, 2)
        ax2.imshow(picture)
        ax2.set_title("Volume.render('slice'): |u| across the tunnel")
        ax2.set_axis_off()
    except RuntimeError as e:
        print(f"no GPU adapter for the picture ({e}); the mesh alone")
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
