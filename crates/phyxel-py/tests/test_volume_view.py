"""A volume seen and exported from Python (docs/gpu.md#drawing-a-volume,
docs/model.md#the-material-and-its-surface): ``Volume.render`` and ``Volume.mesh``."""

import numpy as np
import pytest

import phyxel
from test_phyxel import CLAY


def carved() -> phyxel.Volume:
    sim = phyxel.Simulation(phyxel.Model.from_toml(CLAY), backend="cpu")
    tool = np.array([[0, 0.1, 0.08, -0.03]])  # 3 cm below the top, in the block
    sim.step(200, markers=tool)
    return sim


def test_the_mesh_of_a_block_at_rest_is_closed_and_on_its_faces():
    sim = phyxel.Simulation(phyxel.Model.from_toml(CLAY), backend="cpu", own_source=False)
    v, f, n = sim.mesh()
    assert v.shape[1] == 3 and f.shape[1] == 3 and n.shape == v.shape
    assert v.dtype == np.float32 and f.dtype == np.uint32
    # every edge between exactly two triangles
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all()
    w, h, d = sim.grid
    assert np.allclose(v.min(axis=0)[:2], [0.0, 0.0], atol=1e-5)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-4)


def test_a_carved_block_has_a_tunnel_in_its_mesh_and_its_picture():
    sim = carved()
    v, f, _ = sim.mesh()
    rest = phyxel.Simulation(phyxel.Model.from_toml(CLAY), backend="cpu", own_source=False)
    assert len(f) > len(rest.mesh()[1]), "the tunnel's walls add to the surface"
    try:
        img = sim.render("slice", size=(96, 64), range=0.01, slice=("y", 0.5))
    except RuntimeError as e:  # no adapter at all: the mesh is what a user gets
        pytest.skip(f"no GPU adapter: {e}")
    assert img.shape == (64, 96, 4) and img.dtype == np.uint8
    for view in ("surface", "raymarch"):
        assert sim.render(view, size=(64, 48)).shape == (48, 64, 4)
    with pytest.raises(ValueError, match="one of surface, raymarch, slice"):
        sim.render("xray")
    with pytest.raises(ValueError, match="slice axis"):
        sim.render("slice", slice=("w", 0.5))
