"""The paper's Table 1 configuration stepped from Python, against
`phyxel bench` in the same run (docs/python.md#performance).

1100 × 1100 phyxels (the `bench` preset), 300 markers of radius 10 phyxels
on random walks whose positions NumPy computes for every step: handed over
64 steps' frames a call, and one step a call. Then the cost of a call on a tiny grid, where the simulation itself
costs next to nothing: the binding's overhead.

Last, the first call that hands over N markers (64,000 and 1,000,000):
what a call costs when the engine meets every one of them for the first
time (linear in N; once quadratic).

    python examples/python/bench.py [--grid 1100] [--markers 300] [--steps 640] [--phyxel target/release/phyxel]
    python examples/python/bench.py --small        # a quick run on a small grid (what the tests run)
"""

import argparse
import json
import pathlib
import subprocess
import tempfile
import time

import numpy as np

import phyxel

here = pathlib.Path(__file__).resolve().parents[2]
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--grid", type=int, default=1100)
ap.add_argument("--markers", type=int, default=300)
ap.add_argument("--steps", type=int, default=640, help="timed steps (after a tenth as many to warm up)")
ap.add_argument("--phyxel", default=str(here / "target" / "release" / "phyxel"), help="the phyxel binary to compare with")
ap.add_argument("--repeat", type=int, default=3, help="runs of each, alternated; the medians are reported")
ap.add_argument("--small", action="store_true", help="a quick run: 128 × 128, 64 steps, one repeat, 16,000 markers handed over")
a = ap.parse_args()
if a.small:
    a.grid, a.steps, a.repeat = 128, 64, 1
handed_over = [16_000] if a.small else [64_000, 1_000_000]

model = phyxel.Model.preset("bench").resized(a.grid, a.grid)
pitch = model.check()["pitch"][0]
extent = pitch * a.grid
rng = np.random.default_rng(1)
pos = rng.uniform(0.1, 0.9, (a.markers, 2)) * extent
vel = rng.normal(0, 1, (a.markers, 2))
vel *= (0.5 * extent) / np.linalg.norm(vel, axis=1, keepdims=True)  # across the grid in ~2 s
ids = np.arange(a.markers, dtype=float)


def walk(dt):
    """The markers one step of dt later, bouncing off the grid's edges."""
    global pos
    pos += vel * dt
    out = (pos < 0) | (pos > extent)
    vel[out] *= -1
    pos = np.clip(pos, 0, extent)
    return np.column_stack([ids, pos])


def timed(batch):
    """Steps/s with the markers of each step computed by NumPy and handed
    over `batch` steps at a time (one frame per step, as `phyxel bench`
    moves its scripted markers every step)."""
    sim = phyxel.Simulation(model, backend="cpu")
    dt = model.time_step

    def frames():
        return [walk(dt) for _ in range(batch)] if batch > 1 else walk(dt)

    for _ in range(max(1, a.steps // 10 // batch)):
        sim.step(batch, markers=frames())
    # each call timed on its own, the NumPy work of its frames included; the
    # median, as `phyxel bench` takes the median of its 64-step batches
    per = []
    n = 0
    while n < a.steps:
        t = time.perf_counter()
        sim.step(batch, markers=frames())
        per.append((time.perf_counter() - t) / batch)
        n += batch
    return 1.0 / float(np.median(per)), sim.backend



# the binding's overhead: a call on a 16 × 16 grid, against the same steps in one call
tiny = phyxel.Simulation(phyxel.Model.preset("bench").resized(16, 16), backend="cpu")
m = np.array([[0, 0.008, 0.008]])
k = 2_000 if a.small else 20_000
t = time.perf_counter()
tiny.step(k, markers=m)
inner = (time.perf_counter() - t) / k
t = time.perf_counter()
for _ in range(k):
    tiny.step(1, markers=m)
call = (time.perf_counter() - t) / k
t = time.perf_counter()
for _ in range(k):
    tiny.step(1)
bare_call = (time.perf_counter() - t) / k

exe = pathlib.Path(a.phyxel)


def rust_bench():
    if not exe.is_file():
        return None
    with tempfile.TemporaryDirectory() as d:
        j = pathlib.Path(d) / "bench.json"
        subprocess.run([str(exe), "bench", "--grid", f"{a.grid}x{a.grid}", "--markers", str(a.markers),
                        "--steps", str(a.steps), "--json", str(j)], check=True, capture_output=True)
        return json.loads(j.read_text())["results"][0]["steps_per_s"]


# alternated, so that a shared machine's slow spells fall on both sides
runs = {"rust": [], "batched": [], "per_step": []}
for _ in range(max(1, a.repeat)):
    r = rust_bench()
    if r is not None:
        runs["rust"].append(r)
    b, backend = timed(64)
    runs["batched"].append(b)
    runs["per_step"].append(timed(1)[0])
med = {k: (float(np.median(v)) if v else None) for k, v in runs.items()}
rust, batched, per_step = med["rust"], med["batched"], med["per_step"]

print(f"phyxel from Python — {a.grid}×{a.grid} phyxels, {a.markers} markers, {backend}; medians of {a.repeat} alternated runs")
print(f"{'':38} {'steps/s':>10}")
if rust is not None:
    print(f"{'phyxel bench (Rust, scripted paths)':38} {rust:>10.0f}")
print(f"{'Python, 64 steps a call':38} {batched:>10.0f}" + (f"   {100 * (batched / rust - 1):+.1f} %" if rust else ""))
print(f"{'Python, one step a call':38} {per_step:>10.0f}" + (f"   {100 * (per_step / rust - 1):+.1f} %" if rust else ""))
print(f"a call on 16×16: {call * 1e6:.1f} µs with a marker array, {bare_call * 1e6:.1f} µs without, "
      f"of which the steps {inner * 1e6:.1f} µs: overhead {(call - inner) * 1e6:.1f} µs / {(bare_call - inner) * 1e6:.1f} µs")


# the first call that hands over N markers (each id new to the engine), then a second with the same
for n in handed_over:
    sim = phyxel.Simulation(model, backend="cpu", own_source=False)
    many = np.column_stack([np.arange(n, dtype=float), rng.uniform(0, extent, (n, 2))])
    t = time.perf_counter()
    sim.step(1, markers=many)
    first = time.perf_counter() - t
    t = time.perf_counter()
    sim.step(1, markers=many)
    second = time.perf_counter() - t
    print(f"{n:>9,} markers handed over: first call {first:.3f} s, the next {second:.3f} s")
