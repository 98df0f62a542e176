"""The package as a scientific-Python user meets it, from docs/python.md:
presets that move by themselves, sources that refuse to give nothing,
markers held to the model's stability rule, arguments checked as NumPy
libraries check them, and the habits such libraries have (pickling,
equality, a version, a context manager, pictures in a notebook)."""

import copy
import pickle
import warnings

import numpy as np
import pytest

import phyxel


def small(name, n=48):
    return phyxel.Model.preset(name).resized(n, n)


# -- a preset's own markers -------------------------------------------------


@pytest.mark.parametrize("name", [n for n in phyxel.presets() if n != "bench"])
def test_every_preset_moves_by_itself(name):
    m = phyxel.Model.preset(name)
    if m.depth is not None:
        pytest.skip("a volume")
    s = phyxel.Simulation(m.resized(48, 48), backend="cpu")
    s.step(200)
    assert abs(s.deformation).max() > 0, f"{name} stayed flat"


def test_a_source_that_would_give_nothing_is_refused_naming_what_the_preset_has():
    lake = phyxel.Simulation(small("lake-boats"), backend="cpu", own_source=False)
    with pytest.raises(ValueError, match=r"no scripted paths.*upstream scene `boats`"):
        lake.add_source("paths")
    lake.add_source("own")
    lake.step(50)
    assert len(lake.markers) > 0, "its own markers: the boats"
    bench = phyxel.Simulation(small("bench"), backend="cpu", own_source=False)
    for kind in ("paths", "own"):
        with pytest.raises(ValueError, match="bench has no"):
            bench.add_source(kind)
    ripples = phyxel.Simulation(small("ripples"), backend="cpu", own_source=False)
    ripples.add_source("own")
    ripples.step(100)
    assert abs(ripples.deformation).max() > 0


# -- a marker's own parameters: the model's stability rule -------------------


def test_a_marker_too_stiff_for_the_model_is_refused_as_a_live_parameter_is():
    s = phyxel.Simulation(small("loose-soil-tracks"), backend="cpu", own_source=False)
    with pytest.raises(ValueError) as live:
        s.set("markers.stiffness", 1e12)
    stiff = np.array([[1, 0.5 * 0.048, 0.5 * 0.048, np.nan, np.nan, 1e12, np.nan, np.nan]])
    pitch = s.model.check()["pitch"][0]
    stiff[0, 1:3] = 24 * pitch
    with pytest.raises(ValueError, match=r"the marker with id 1: its own parameters: the model is unstable") as own:
        s.step(10, markers=stiff)
    # the same words as the model's refusal, for the marker's own values
    assert "markers.stiffness" in str(own.value) and "markers.stiffness" in str(live.value)
    assert s.steps == 0, "nothing was stepped"
    # a marker's own values within the rule are taken
    ok = stiff.copy()
    ok[0, 5] = s.get("markers.stiffness") * 1.5
    s.step(10, markers=ok)
    assert np.isfinite(s.heights).all() and abs(s.deformation).max() < 1.0
