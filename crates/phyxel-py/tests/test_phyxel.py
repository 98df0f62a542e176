"""The Python package as a user calls it: models, simulations, markers
from NumPy, fields without copies, rendering, upstream scenes, errors."""

import os
import pathlib
import subprocess
import threading

import numpy as np
import pytest

import phyxel

REPO = pathlib.Path(__file__).resolve().parents[3]
CSV = REPO / "data" / "two-markers.csv"


def require_gpu():
    """The GPU tests need an adapter (Mesa's llvmpipe will do); with
    PHYXEL_REQUIRE_GPU=1 (CI) a missing one fails instead of skipping."""
    try:
        s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(16, 16), backend="gpu")
        s.render(size=(16, 16))
    except ValueError as e:
        if os.environ.get("PHYXEL_REQUIRE_GPU") == "1":
            raise
        pytest.skip(f"no GPU adapter: {e}")


def phyxel_bin():
    for p in [os.environ.get("PHYXEL_BIN"), REPO / "target" / "debug" / "phyxel", REPO / "target" / "release" / "phyxel"]:
        if p and pathlib.Path(p).is_file():
            return str(p)
    if os.environ.get("PHYXEL_REQUIRE_BIN") == "1":
        raise FileNotFoundError("the phyxel binary: build it (cargo build) or set PHYXEL_BIN")
    pytest.skip("no phyxel binary (cargo build, or PHYXEL_BIN)")


# -- models ------------------------------------------------------------------


def test_the_presets_are_listed_and_load():
    names = phyxel.presets()
    assert {"ripples", "lake-boats", "loose-soil-tracks", "fossil-soft"} <= set(names)
    for n in names:
        m = phyxel.Model.preset(n)
        assert m.name and m.grid[0] > 0
    assert "smoke" in phyxel.scenes()


def test_a_model_round_trips_through_toml_and_dict():
    m = phyxel.Model.preset("sandy-terrain")
    back = phyxel.Model.from_toml(m.to_toml())
    assert back.check() == m.check()
    d = {"grid": {"size": [32, 24], "extent": [0.32, 0.24]}, "ground": {"law": "plastic", "stiffness": 800.0}}
    m = phyxel.Model.from_dict(d)
    assert m.grid == (32, 24)
    c = m.check()
    assert c["stable"] and c["margin"] > 0 and c["grid"] == (32, 24)


def test_a_model_file_loads_by_its_path(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text(phyxel.Model.preset("ripples").resized(40, 40).to_toml())
    assert phyxel.Model.from_toml(str(p)).grid == (40, 40)


def test_bad_models_say_which_key():
    with pytest.raises(ValueError, match="stifness"):
        phyxel.Model.from_dict({"ground": {"stifness": 3.0}})
    with pytest.raises(ValueError, match="ground.stiffness"):
        phyxel.Model.from_dict({"grid": {"size": [16, 16]}, "ground": {"stiffness": -3.0}})
    with pytest.raises(ValueError, match="grid"):
        phyxel.Model.from_dict({"ground": {"stiffness": 3.0}})
    with pytest.raises(ValueError, match="no-such-preset"):
        phyxel.Model.preset("no-such-preset")
    with pytest.raises(ValueError, match="to 8192|phyxels"):
        phyxel.Model.preset("ripples").resized(1, 10)


def test_an_unstable_model_is_refused_unless_forced():
    d = {"grid": {"size": [16, 16]}, "ground": {"stiffness": 1e9}, "markers": {"stiffness": 1e3, "radius": 2.0}}
    with pytest.raises(ValueError, match="force=True"):
        phyxel.Model.from_dict(d)
    m = phyxel.Model.from_dict(d, force=True)
    assert not m.check()["stable"]
    with pytest.raises(ValueError, match="force=True"):
        phyxel.Simulation(m)
    s = phyxel.Simulation(m, backend="cpu", force=True)
    with pytest.raises(phyxel.Diverged) as e:
        s.step(2000, markers=[[0, 8.0, 8.0]])  # the default pitch is 1
    assert e.value.step > 0 and 0 <= e.value.i < 16 and 0 <= e.value.j < 16
    assert np.isfinite(s.heights).all(), "the state stays at the last finite step"


# -- stepping ----------------------------------------------------------------


def test_python_and_the_cli_agree_bit_for_bit(tmp_path):
    """The preset's own paths stepped from Python and by `phyxel run`."""
    exe = phyxel_bin()
    out = tmp_path / "run"
    subprocess.run(
        [exe, "run", "--preset", "ripples", "--grid", "48x48", "--steps", "300", "--every", "300",
         "--format", "npy", "--backend", "cpu", "--gif", "false", "--out", str(out)],
        check=True, capture_output=True,
    )
    cli = np.load(out / "frame_000300.npy")
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(48, 48), backend="cpu")
    s.add_source("paths")
    s.step(300)
    assert cli.shape == (48, 48)
    assert np.array_equal(s.deformation, cli), "the same steps give the same bits"


def test_a_motion_file_agrees_with_the_cli_too(tmp_path):
    exe = phyxel_bin()
    out = tmp_path / "run"
    subprocess.run(
        [exe, "run", "--preset", "loose-soil-tracks", "--markers", str(CSV), "--steps", "120", "--every", "120",
         "--format", "npy", "--backend", "cpu", "--gif", "false", "--out", str(out)],
        check=True, capture_output=True,
    )
    s = phyxel.Simulation(phyxel.Model.preset("loose-soil-tracks"), backend="cpu")
    s.add_source("file", str(CSV), interpolate=False)
    s.step(120)
    assert np.array_equal(s.deformation, np.load(out / "frame_000120.npy"))
    assert s.markers.shape == (2, 4)


def test_markers_from_numpy_engrave_and_stay_until_given_again():
    m = phyxel.Model.preset("loose-soil-tracks").resized(64, 64)
    s = phyxel.Simulation(m, backend="cpu")
    # 2D markers (id, x, y): they sit at the model's marker height and press
    s.step(50, markers=np.array([[1, 0.3, 0.3], [2, 0.45, 0.2]]))
    assert s.markers.shape == (2, 4) and np.isnan(s.markers[:, 3]).all()
    assert s.deformation.min() < -0.005
    s.step(10)
    assert s.markers.shape == (2, 4), "held"
    s.step(10, markers=np.zeros((0, 3)))
    assert s.markers.shape == (0, 4), "lifted"


def test_each_markers_own_parameters_change_the_imprint():
    m = phyxel.Model.preset("loose-soil-tracks").resized(128, 128)  # a pitch of 1 cm
    dents = []
    for radius in (0.03, 0.09):
        s = phyxel.Simulation(m, backend="cpu")
        rest = float(s.heights[64, 64])
        # a 3D sphere whose bottom is 1 cm below the rest surface
        a = np.zeros(1, dtype=[("id", "u4"), ("x", "f8"), ("y", "f8"), ("z", "f8"), ("radius", "f4")])
        a[0] = (7, 0.64, 0.64, rest + radius - 0.01, radius)
        s.step(300, markers=a)
        dents.append(int((s.deformation < -1e-3).sum()))
    assert dents[1] > 2 * dents[0] > 0, f"a wider marker presses a wider print: {dents}"


def test_bad_markers_are_refused_saying_what():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32), backend="cpu")
    with pytest.raises(ValueError, match="shape"):
        s.step(1, markers=np.zeros((2, 5)))
    with pytest.raises(ValueError, match="numbers"):
        s.step(1, markers=np.array([["a", "b", "c"]]))
    with pytest.raises(ValueError, match="finite"):
        s.step(1, markers=[[0, np.nan, 0.1]])
    with pytest.raises(ValueError, match="id"):
        s.step(1, markers=[[-1, 0.1, 0.1]])
    with pytest.raises(ValueError, match="twice"):
        s.step(1, markers=[[3, 0.1, 0.1], [3, 0.2, 0.2]])
    with pytest.raises(ValueError, match="radius"):
        s.step(1, markers=np.array([(1, 0.1, 0.1, -2.0)], dtype=[("id", "u4"), ("x", "f8"), ("y", "f8"), ("radius", "f8")]))
    with pytest.raises(ValueError, match="colour"):
        s.step(1, markers=np.array([(1, 0.1, 0.1, 2.0)], dtype=[("id", "u4"), ("x", "f8"), ("y", "f8"), ("colour", "f8")]))
    with pytest.raises(ValueError, match="≥ 0"):
        s.step(-1)
    assert s.steps == 0, "nothing was stepped"


def test_live_parameters_change_or_are_refused():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32), backend="cpu")
    names = dict(phyxel.live_parameters())
    assert "ground.stiffness" in names
    s.set("ground.stiffness", 300.0)
    assert "300" in s.model.to_toml()
    with pytest.raises(ValueError):
        s.set("ground.stifness", 1.0)
    with pytest.raises(ValueError, match="unstable|lower"):
        s.set("ground.stiffness", 1e12)
    with pytest.raises(ValueError):
        phyxel.Simulation(phyxel.Model.preset("ripples"), backend="tpu")
    with pytest.raises(ValueError, match="source kind"):
        s.add_source("carrier-pigeon")


# -- fields without copies ---------------------------------------------------


def test_cpu_fields_are_views_of_the_simulation():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32), backend="cpu")
    s.add_source("paths")
    s.step(50)
    h = s.heights
    assert h.dtype == np.float32 and h.shape == (32, 32)
    assert h.base is s._native, "no copy: the array's base is the simulation"
    assert not h.flags.writeable
    with pytest.raises(ValueError):
        h[0, 0] = 1.0
    kept = h.copy()
    s.step(50)
    assert np.isfinite(h).all(), "after the next step the view is still safe to read"
    assert not np.array_equal(s.heights, kept)
    del s
    assert np.isfinite(h).all(), "the view keeps the simulation alive"
    assert isinstance(phyxel.Simulation(phyxel.Model.preset("ripples").resized(16, 16)).rest_lengths, np.ndarray)


def test_a_view_outlives_steps_and_resets():
    """The CPU state's buffers are swapped and reset in place, never
    reallocated, so an old view always reads the simulation's memory."""
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(24, 24), backend="cpu")
    s.add_source("paths")
    views = [s.heights]
    for _ in range(3):
        s.step(7)
        views.append(s.heights)
    s.reset()
    assert (s.heights == s.heights[0, 0]).all(), "at rest"
    assert all(v.shape == (24, 24) and np.isfinite(v).all() for v in views)
    assert s.steps == 0


def test_long_steps_release_the_gil_and_report_progress():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(64, 64), backend="cpu")
    s.add_source("paths")
    seen = []
    ticks = []
    t = threading.Thread(target=lambda: [ticks.append(1) for _ in range(1000)])
    t.start()
    s.step(10_000, progress=lambda done, n: seen.append((done, n)))
    t.join()
    # progress after each chunk of about 0.1 s (test_threads_and_signals.py holds the timing)
    assert seen[-1] == (10_000, 10_000) and all(a[0] < b[0] for a, b in zip(seen, seen[1:]))
    assert len(ticks) == 1000


# -- the GPU and pictures ----------------------------------------------------


def test_the_gpu_agrees_with_the_cpu():
    require_gpu()
    m = phyxel.Model.preset("loose-soil-tracks").resized(48, 48)
    out = []
    for backend in ("cpu", "gpu"):
        s = phyxel.Simulation(m, backend=backend)
        s.add_source("own")  # its vehicles (its paths were none: that test once compared two flat coats)
        s.step(200)
        out.append(s.deformation)
        assert backend in s.backend
    assert abs(out[0]).max() > 0, "the vehicles engraved it"
    assert np.array_equal(out[0], out[1])


def test_render_returns_an_rgba_picture():
    require_gpu()
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(48, 48), backend="cpu")
    s.add_source("paths")
    s.step(100)
    for mode in ("colormap", "bump", "water", "displacement"):
        img = s.render(mode=mode, size=(80, 60))
        assert img.shape == (60, 80, 4) and img.dtype == np.uint8
        assert img[..., :3].std() > 0
    img = s.render(size=(64, 64), colormap="viridis")
    assert img.shape == (64, 64, 4)
    with pytest.raises(ValueError, match="colour map"):
        s.render(colormap="sepia")
    with pytest.raises(ValueError, match="rendering method"):
        s.render(mode="oil")


def test_render_writes_a_video(tmp_path):
    require_gpu()
    out = tmp_path / "ripples.gif"
    phyxel.render(phyxel.Model.preset("ripples").resized(32, 32), str(out), seconds=0.2, fps=10, size=(48, 48))
    assert out.stat().st_size > 0
    with pytest.raises(ValueError, match="picture"):
        with phyxel.Video(str(tmp_path / "x.gif"), (16, 16)) as v:
            v.push(np.zeros((8, 8, 4), np.uint8))


# -- upstream scenes ---------------------------------------------------------


def test_an_upstream_scene_coated_from_python():
    scene = phyxel.upstream.Scene("vehicles")
    assert scene.pairing == "loose-soil-tracks"
    m = phyxel.Model.preset(scene.pairing)
    s = phyxel.Simulation(m, backend="cpu")
    for _ in range(20):
        scene.advance_to(s.time)
        s.step(10, markers=scene.markers())
    assert scene.markers().shape[1] == 8 and scene.positions.shape[1] == 3
    assert s.deformation.min() < -1e-3, "the wheels left tracks"
    with pytest.raises(ValueError, match="no built-in scene"):
        phyxel.upstream.Scene("no-such-scene")


def test_markers_may_come_one_frame_per_step():
    """Frames for each step of a batch give the same steps as one call a step."""
    m = phyxel.Model.preset("loose-soil-tracks").resized(64, 64)
    frames = [np.array([[1, 0.2 + 0.002 * k, 0.3], [2, 0.4, 0.3 - 0.001 * k]]) for k in range(40)]
    a = phyxel.Simulation(m, backend="cpu")
    a.step(40, markers=frames)
    b = phyxel.Simulation(m, backend="cpu")
    for f in frames:
        b.step(1, markers=f)
    assert np.array_equal(a.deformation, b.deformation)
    assert a.markers[0, 1] == pytest.approx(0.2 + 0.002 * 39)
    a.step(5)
    assert a.markers[0, 1] == pytest.approx(0.2 + 0.002 * 39), "the last frame is held"
    c = phyxel.Simulation(m, backend="cpu")
    c.step(40, markers=np.stack(frames))
    assert np.array_equal(c.deformation, b.deformation), "an (n, N, 3) array is n frames"
    with pytest.raises(ValueError, match="frames for"):
        c.step(3, markers=frames[:2])


def test_a_simulation_starts_from_given_heights():
    m = phyxel.Model.preset("ripples").resized(32, 32)
    s = phyxel.Simulation(m, backend="cpu")
    z = s.heights.copy()
    z[16, 16] += 0.05  # a bump, released at rest
    s.set_heights(z)
    assert np.array_equal(s.heights, z) and s.steps == 0
    assert not s.velocity.any(), "at rest"
    s.step(30)
    assert s.heights[16, 16] < z[16, 16], "the bump falls and spreads"
    with pytest.raises(ValueError, match="shape"):
        s.set_heights(np.zeros((8, 8)))
    bad = z.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="row 3, column 4"):
        s.set_heights(bad)


def test_given_heights_agree_on_the_gpu():
    require_gpu()
    m = phyxel.Model.preset("ripples").resized(32, 32)
    out = []
    for backend in ("cpu", "gpu"):
        s = phyxel.Simulation(m, backend=backend)
        z = s.heights.copy()
        z[10:14, 20:22] += 0.03
        s.step(5)
        s.set_heights(z)
        s.step(40)
        out.append(s.deformation)
    assert np.array_equal(out[0], out[1])


def test_reactions_and_a_udp_output_reach_a_receiver():
    """What the markers feel, tracked and sent as forces frames to a socket."""
    import socket
    import struct

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    sim = phyxel.Simulation(phyxel.Model.preset("ripples").resized(48, 40), backend="cpu")
    sim.add_source("paths")
    assert sim.reactions().shape == (0, 4)
    index = sim.add_output("udp", "127.0.0.1:%d" % rx.getsockname()[1], rate=100.0)
    assert index == 0
    sim.step(100)
    felt = sim.reactions()
    assert felt.shape[1] == 4 and len(felt) > 0
    frames = []
    for _ in range(10):
        frames.append(rx.recv(65536))
    flag, n, frame = struct.unpack("<III", frames[-1][:12])
    assert flag == 0xFFFFFFFD and frame == 9 and len(frames[-1]) == 12 + 20 * n
    # the last frame is the last step's reactions: ids and forces agree
    rec = np.frombuffer(frames[-1][12:], dtype=[("id", "<u4"), ("force", "<f4"), ("depth", "<f4"), ("contacts", "<u4"), ("area", "<f4")])
    assert np.array_equal(rec["id"], felt[:, 0].astype(np.uint32))
    assert np.allclose(rec["force"], felt[:, 1])
    out = sim.outputs()
    assert out[0]["sent"] == 10 and out[0]["errors"] == 0
    with pytest.raises(ValueError, match="not an output kind"):
        sim.add_output("smoke-signals", "x")
    assert sim.remove_output(0)


def test_the_shared_field_maps_with_numpy():
    sim = phyxel.Simulation(phyxel.Model.preset("ripples").resized(48, 40), backend="cpu")
    sim.add_source("paths")
    name = "phyxel-pytest-%d" % os.getpid()
    sim.add_output("shm", name, rate=50.0)
    sim.step(200)
    path = sim.outputs()[0]["file"]
    head = np.memmap(path, dtype=np.uint8, mode="r", shape=(64,))
    assert bytes(head[:8]) == b"PHYXSHM1"
    w, h = head[16:24].view("<u4")
    field = np.memmap(path, dtype="<f4", mode="r", offset=64, shape=(h, w))
    assert (w, h) == (48, 40)
    assert np.array_equal(np.asarray(field), sim.deformation)


# -- volumes (the 3D DPCM) ------------------------------------------------

CLAY = """
[grid]
size = [20, 16, 8]
extent = [0.2, 0.16, 0.08]
[time]
step = 0.001
mass = 0.001
[ground]
law = "plastic"
stiffness = 20.0
viscosity = 0.2
threshold = 0.001
[neighbours]
topology = "faces"
stiffness = 1.0
viscosity = 0.05
[markers]
radius = 0.03
stiffness = 300.0
viscosity = 0.2
[boundary.faces]
top = "free"
"""


def test_a_volume_steps_and_its_displacement_is_a_block_of_vectors():
    m = phyxel.Model.from_toml(CLAY)
    assert m.depth == 8 and m.check()["depth"] == 8
    sim = phyxel.Simulation(m)
    assert isinstance(sim, phyxel.Volume) and isinstance(sim, phyxel.Simulation)
    assert sim.grid == (20, 16, 8)
    tool = np.array([[0, 0.1, 0.08, -0.03]])  # id, x, y, z: 3 cm below the top, in the block
    sim.track_reactions()
    assert sim.step(200, markers=tool) == 200
    u = sim.displacement
    assert u.shape == (8, 16, 20, 3) and u.dtype == np.float32
    # pushed out of the tool's sphere, sideways too; kept in the plastic rest
    assert np.abs(u[..., 0]).max() > 1e-3 and np.abs(u[..., 1]).max() > 1e-3
    assert np.abs(sim.rest).max() > 1e-3
    r = sim.reactions()
    assert r.shape == (1, 6) and r[0, 0] == 0 and r[0, 5] > 0
    with pytest.raises(TypeError, match="a volume"):
        sim.heights
    sim.reset()
    assert sim.steps == 0 and np.abs(sim.displacement).max() == 0


def test_an_unstable_volume_is_refused_in_words():
    with pytest.raises(ValueError, match="unstable"):
        phyxel.Model.from_toml(CLAY.replace("stiffness = 300.0", "stiffness = 9000.0"))
    m = phyxel.Model.from_toml(CLAY.replace("stiffness = 300.0", "stiffness = 9000.0"), force=True)
    assert phyxel.Simulation(m, force=True).grid == (20, 16, 8)


def test_a_volume_on_the_gpu_gives_the_cpus_block():
    m = phyxel.Model.from_toml(CLAY)
    tool = np.array([[0, 0.1, 0.08, -0.03]])
    cpu = phyxel.Simulation(m, backend="cpu")
    gpu = phyxel.Simulation(m, backend="gpu")
    assert "gpu" in gpu.backend and "cpu" in cpu.backend
    for s in (cpu, gpu):
        s.step(60, markers=tool)
    a, b = cpu.displacement, gpu.displacement
    assert np.abs(a).max() > 1e-3
    assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max()
