"""Sound from Python (docs/audio.md): ``Simulation.listen`` steps a sounding
model and returns what its listening points heard, a sample a step."""

import numpy as np
import pytest

import phyxel


def membrane() -> phyxel.Simulation:
    return phyxel.Simulation(phyxel.Model.preset("struck-membrane"), backend="cpu")


def test_the_model_s_own_points_in_stereo_a_sample_a_step():
    sim = membrane()
    a = sim.listen(n=4800)
    assert a.shape == (4800, 2) and a.dtype == np.float32
    assert np.abs(a).max() > 0.05, "the strike is heard"
    # the same points go on where the last call stopped
    b = sim.listen(n=120)
    assert b.shape == (120, 2)
    assert sim.steps == 4920


def test_a_point_hears_the_lowest_mode_loudest():
    sim = membrane()
    x = sim.listen([(20, 27)], n=48000, gain=60.0)[:, 0]
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    f = np.fft.rfftfreq(len(x), 1 / 48000)
    band = (f > 100) & (f < 2000)
    peak = f[band][np.argmax(spectrum[band])]
    assert abs(peak - 221.6) < 1.0, f"the loudest frequency is {peak} Hz"


def test_points_as_dicts_to_channels_and_a_marker_s_force():
    sim = membrane()
    a = sim.listen([{"phyxel": (20, 27), "channel": 1, "gain": 60.0}, {"marker": 0, "gain": 1.0, "channel": 0}], n=2400, channels=2)
    assert a.shape == (2400, 2)
    # the marker strikes from 2 ms to 3.5 ms: its contact force is heard then,
    # nothing before it comes, and after it leaves only the DC blocker's tail (20 Hz)
    force = np.abs(a[:, 0])
    assert np.all(force[:96] == 0)
    assert force[96:168].max() > 0
    assert force[2300:].max() < 0.05 * force[96:168].max()
    assert np.abs(a[:, 1]).max() > 0


@pytest.mark.parametrize(
    "points, message",
    [
        ([(99, 1)], "outside the 64×64 grid"),
        ([{"phyxel": (1, 1), "quantity": "force"}], "marker's"),
        ([{"phyxel": (1, 1), "channel": 3}], "channel 3 of 1"),
        ([(1, 1)], None),
    ],
)
def test_a_bad_point_is_refused_by_number(points, message):
    sim = membrane()
    if message is None:
        assert sim.listen(points, n=10, channels=1).shape == (10, 1)
        return
    with pytest.raises(ValueError, match=message):
        sim.listen(points, n=10, channels=1)
    assert sim.steps == 0, "nothing was stepped"


def test_a_model_without_points_says_how_to_give_them():
    sim = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32))
    with pytest.raises(ValueError, match="no listening point"):
        sim.listen(n=10)
    assert sim.listen([(3, 4)], n=10).shape == (10, 1)
    sim.stop_listening()
    sim.step(50)
    assert sim.steps == 60
