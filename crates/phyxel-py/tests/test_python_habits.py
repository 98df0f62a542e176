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


# -- arguments checked as NumPy libraries check them -------------------------


def test_a_png_is_the_last_picture_for_video_and_render(tmp_path):
    v = phyxel.Video(str(tmp_path / "still.png"), (32, 24))
    for k in range(3):
        v.push(np.full((24, 32, 4), 60 * k, np.uint8))
    v.finish()
    assert (tmp_path / "still.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "still.png" in repr(v) and "3 frames" in repr(v) and str(v.path).endswith("still.png")
    assert v.size == (32, 24) and v.fps == 30.0 and "mp4" in phyxel.Video.__doc__
    try:
        out = phyxel.render(small("ripples", 32), str(tmp_path / "r.png"), seconds=0.1, size=(32, 24))
    except ValueError as e:  # no adapter at all: the render needs one
        pytest.skip(f"no GPU adapter: {e}")
    assert out.endswith("r.png") and (tmp_path / "r.png").stat().st_size > 0


def test_numpy_scalars_and_arrays_go_into_a_model_dict():
    d = {"grid": {"size": np.array([64, 48]), "extent": [np.float32(0.5), np.float64(0.375)]}, "time": {"step": np.float64(0.001)}}
    m = phyxel.Model.from_dict(d)
    assert m.grid == (64, 48)
    m2 = phyxel.Model.from_dict({"grid": {"size": [np.int64(64), np.int32(48)]}})
    assert m2.grid == (64, 48)


def test_a_number_of_steps_is_an_integer():
    s = phyxel.Simulation(small("ripples", 16), backend="cpu")
    for bad in ("3", 1.7, None):
        with pytest.raises(TypeError, match="integer"):
            s.step(bad)
    assert s.steps == 0
    s.step(np.int64(2))
    assert s.steps == 2


def test_complex_markers_are_refused_not_cast():
    s = phyxel.Simulation(small("ripples", 16), backend="cpu")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="complex"):
            s.step(1, markers=np.array([[1, 0.5 + 1j, 0.5]]))


def test_more_threads_than_a_machine_can_use_are_refused():
    with pytest.raises(ValueError, match="threads = 1000"):
        phyxel.Simulation(small("ripples", 16), threads=1000)
    phyxel.Simulation(small("ripples", 16), threads=1)


def test_asking_for_reactions_again_keeps_them():
    s = phyxel.Simulation(small("ripples", 32), backend="cpu")
    s.track_reactions()
    s.step(200)
    felt = s.reactions()
    assert len(felt) > 0
    s.track_reactions()
    assert np.array_equal(s.reactions(), felt)


def test_heights_of_the_wrong_shape_are_refused_in_words():
    s = phyxel.Simulation(small("ripples", 32), backend="cpu")
    with pytest.raises(ValueError, match=r"expected an \(H, W\) = \(32, 32\) array, got shape \(1024,\)"):
        s.set_heights(np.zeros(1024))


def test_a_scene_of_one_mass_says_mass():
    assert repr(phyxel.upstream.Scene("smoke")).startswith('Scene("smoke", 1 mass,')
    assert "12 masses" in repr(phyxel.upstream.Scene("boats"))


# -- the habits of NumPy libraries -------------------------------------------


def test_a_model_pickles_copies_and_compares():
    m = small("lake-boats")
    for back in (pickle.loads(pickle.dumps(m)), copy.copy(m), copy.deepcopy(m)):
        assert back == m and hash(back) == hash(m)
        assert back.to_toml() == m.to_toml()
    assert m != small("ripples") and m != "lake-boats"
    # the lake's coast map still resolves after a round trip
    phyxel.Simulation(pickle.loads(pickle.dumps(m)), backend="cpu").step(1)
    d = m.to_dict()
    assert d["grid"]["size"] == [48, 48] and phyxel.Model.from_dict(d) == m


def test_a_version_and_a_clean_namespace():
    assert isinstance(phyxel.__version__, str) and phyxel.__version__.count(".") >= 2
    for leaked in ("os", "sys", "tempfile", "json", "stat"):
        assert not hasattr(phyxel, leaked), leaked
    assert set(phyxel.__all__) <= set(dir(phyxel))


def test_coordinates_for_imshow():
    m = small("ripples", 40)
    x0, x1, y0, y1 = m.extent
    assert m.x.shape == (40,) and m.y.shape == (40,)
    pitch = (x1 - x0) / 40
    assert np.allclose(m.x[0], x0 + pitch / 2) and np.allclose(m.x[-1], x1 - pitch / 2)
    assert np.allclose(np.diff(m.y), (y1 - y0) / 40)


def test_a_simulation_is_a_context_manager_that_closes_its_ports():
    import socket

    with phyxel.Simulation(small("ripples", 16), backend="cpu", own_source=False) as s:
        assert s.last_source_address is None
        s.add_source("udp", "127.0.0.1:0")
        host, port = s.last_source_address.rsplit(":", 1)
        s.step(1)
    # the port is free again: another socket can bind it
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.bind((host, int(port)))
    b.close()
    assert s.steps == 1, "the state stays readable"


def test_a_notebook_shows_the_coat():
    s = phyxel.Simulation(small("ripples", 32), backend="cpu")
    s.step(100)
    png = s._repr_png_()
    if png is None:
        pytest.skip("no GPU adapter to draw with")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import struct
    import zlib

    w, h = struct.unpack(">II", png[16:24])
    assert (w, h) == (480, 480)
    # the IDAT decompresses to h rows of 1 + 4w bytes
    at = png.index(b"IDAT")
    n = struct.unpack(">I", png[at - 4:at])[0]
    assert len(zlib.decompress(png[at + 4:at + 4 + n])) == h * (1 + 4 * w)


def test_progress_true_uses_tqdm_where_it_is_installed(monkeypatch, capsys):
    import sys
    import types

    updates = []

    class FakeTqdm:
        def __init__(self, total, unit):
            self.total = total

        def update(self, k):
            updates.append(k)

        def close(self):
            updates.append("closed")

    auto = types.ModuleType("tqdm.auto")
    auto.tqdm = FakeTqdm
    monkeypatch.setitem(sys.modules, "tqdm", types.ModuleType("tqdm"))
    monkeypatch.setitem(sys.modules, "tqdm.auto", auto)
    s = phyxel.Simulation(small("ripples", 16), backend="cpu")
    s.step(500, progress=True)
    assert updates[-1] == "closed" and sum(updates[:-1]) == 500
    # without tqdm and without a terminal: plain text lines
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    s.step(300, progress=True)
    assert "300/300 steps" in capsys.readouterr().err


def test_a_volume_holds_a_marker_s_own_parameters_to_its_own_margin():
    import pathlib

    clay = pathlib.Path(__file__).resolve().parents[3] / "data" / "volumes" / "clay-block.toml"
    v = phyxel.Simulation(phyxel.Model.from_toml(str(clay)), backend="cpu", own_source=False)
    stiff = np.array([[1, 0.1, 0.1, 0.0, np.nan, 1e12, np.nan, np.nan]])
    with pytest.raises(ValueError, match="the marker with id 1: its own parameters: the model is unstable"):
        v.step(2, markers=stiff)
    assert v.steps == 0
    v.step(2, markers=stiff[:, :4])  # the same marker with the model's parameters
    assert v.steps == 2
