"""What a scientific-Python user does besides stepping: a second thread
that looks at a simulation while it steps, Ctrl-C on a long run, progress
that comes by time. Each runs in a subprocess with a timeout, so that a
hang fails the test instead of hanging the suite (docs/python.md#threads)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import phyxel


def run(code: str, timeout: float = 120) -> str:
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_two_threads_on_one_simulation_and_one_scene_do_not_hang():
    out = run(
        """
        import threading, time, phyxel
        s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(512, 512))
        t = threading.Thread(target=lambda: s.step(3000))
        t.start(); time.sleep(0.1)
        seen = s.steps                     # once: never returned
        shape = s.heights.shape
        s.step(10)                         # a second stepper takes its turn between chunks
        r = repr(s)
        t.join()
        assert s.steps == 3010, s.steps
        sc = phyxel.upstream.Scene("smoke")
        u = threading.Thread(target=lambda: sc.step(400000))
        u.start(); time.sleep(0.1)
        now = sc.time                      # once: never returned either
        u.join()
        print("ok", seen < 3010, shape, r.startswith("Simulation("), now < sc.time)
        """,
        timeout=300,
    )
    assert out.split() == ["ok", "True", "(512,", "512)", "True", "True"], out


def test_progress_comes_by_time_not_by_a_count_of_steps():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(256, 256))
    calls = []
    t0 = time.monotonic()
    s.step(1, progress=lambda d, n: None)  # warm
    s.step(4000, progress=lambda done, n: calls.append((time.monotonic(), done)))
    took = time.monotonic() - t0
    assert calls[-1][1] == 4000
    if took > 0.6:
        gaps = [b[0] - a[0] for a, b in zip(calls, calls[1:])]
        assert len(calls) >= 4 and max(gaps) < 0.4, (len(calls), max(gaps), took)


def test_ctrl_c_arrives_within_half_a_second_on_the_paper_s_grid():
    code = textwrap.dedent(
        """
        import sys, time, phyxel
        s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(1100, 1100), backend="cpu")   # the paper's grid
        assert s.grid == (1100, 1100), s.grid
        s.step(1)
        print("stepping", flush=True)
        try:
            s.step(10**7)
        except KeyboardInterrupt:
            print("interrupted", s.steps, flush=True)
        """
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "stepping", p.stderr.read()
    time.sleep(1.0)
    t = time.monotonic()
    p.send_signal(signal.SIGINT)
    line = p.stdout.readline()
    waited = time.monotonic() - t
    p.wait(timeout=60)
    assert line.startswith("interrupted"), line + p.stderr.read()
    assert waited < 0.5, f"Ctrl-C took {waited:.2f} s to arrive"


def test_a_scene_advances_to_finite_times_only_and_stops_on_ctrl_c():
    sc = phyxel.upstream.Scene("smoke")
    for t in (float("inf"), float("nan"), float("-inf")):
        with pytest.raises(ValueError, match="finite"):
            sc.advance_to(t)
    assert sc.advance_to(-1.0) == 0
    code = textwrap.dedent(
        """
        import phyxel
        sc = phyxel.upstream.Scene("smoke")
        print("advancing", flush=True)
        try:
            sc.advance_to(1e12)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        """
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "advancing", p.stderr.read()
    time.sleep(0.5)
    t = time.monotonic()
    p.send_signal(signal.SIGINT)
    line = p.stdout.readline()
    assert line.strip() == "interrupted" and time.monotonic() - t < 0.5, line + p.stderr.read()
    p.wait(timeout=30)


def test_the_first_step_handing_over_many_markers_is_not_quadratic():
    """Not a speed test: a complexity one. Before, the first call with N new
    markers compared each with its neighbours along x — 3.2 s for 64,000,
    over 120 s for a million — where the next call took 0.05 s; here the
    first call may cost a few times the next, never a hundred."""
    import numpy as np

    n = 200_000
    s = phyxel.Simulation(phyxel.Model.preset("ripples"), backend="cpu", own_source=False)
    rng = np.random.default_rng(1)
    a = np.column_stack([np.arange(n, dtype=float), rng.uniform(0, 1, (n, 2))])
    t = time.perf_counter()
    s.step(1, markers=a)
    first = time.perf_counter() - t
    t = time.perf_counter()
    s.step(1, markers=a)
    second = time.perf_counter() - t
    assert first < 10 * second + 1.0, (first, second)
