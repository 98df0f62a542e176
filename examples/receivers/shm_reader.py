#!/usr/bin/env python3
"""Read phyxel's latest field from shared memory, without a copy by the
writer and never a torn frame (docs/output.md#shared-memory---shm-name).

    phyxel listen --upstream smoke --shm phyxel-field
    python3 examples/receivers/shm_reader.py /dev/shm/phyxel-field

The file is a 64-byte header (magic PHYXSHM1, version, header size, width,
height, step, time, frames written, a sequence counter written last) then
width × height little-endian f32: the deformation in metres, row-major.
The sequence is odd while phyxel writes; a copy is whole when the sequence
is the same even number before and after it.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

HEADER = 64


def open_field(path):
    """The header's numbers and a NumPy view (numpy.memmap) of the field."""
    head = np.memmap(path, dtype=np.uint8, mode="r", shape=(HEADER,))
    if bytes(head[:8]) != b"PHYXSHM1":
        raise SystemExit(f"{path}: not a phyxel shared field (no PHYXSHM1 magic)")
    w, h = (int(v) for v in head[16:24].view("<u4"))
    field = np.memmap(path, dtype="<f4", mode="r", offset=HEADER, shape=(h, w))
    return head, field


def read_whole(head, field, tries=1000):
    """A copy of the field that no write tore: (step, time, frames, array)."""
    seq = head[48:56].view("<u8")
    for _ in range(tries):
        before = int(seq[0])
        if before % 2:
            continue  # a frame is being written
        step = int(head[24:32].view("<u8")[0])
        t = float(head[32:40].view("<f8")[0])
        frames = int(head[40:48].view("<u8")[0])
        copy = np.array(field)
        if int(seq[0]) == before:
            return step, t, frames, copy
    raise RuntimeError("the writer never paused long enough to copy the field")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("path", help="the shared file (/dev/shm/NAME)")
    ap.add_argument("--seconds", type=float, default=None, help="stop after S seconds (default: Ctrl-C)")
    ap.add_argument("--wait", type=float, default=10.0, help="wait up to S seconds for the file to appear")
    ap.add_argument("--json", help="write what was read as JSON into FILE at the end")
    a = ap.parse_args()
    start = time.monotonic()
    while not os.path.exists(a.path):
        if time.monotonic() - start > a.wait:
            raise SystemExit(f"{a.path}: no such file after {a.wait} s — is phyxel running with --shm?")
        time.sleep(0.05)
    time.sleep(0.05)
    head, field = open_field(a.path)
    h, w = field.shape
    print(f"{a.path}: a {w}×{h} field", flush=True)
    seen = {"reads": 0, "distinct_frames": 0, "last_step": None, "size": [w, h], "deepest": 0.0}
    last = None
    try:
        while a.seconds is None or time.monotonic() - start < a.seconds:
            if not os.path.exists(a.path):
                break  # the run ended
            try:
                step, t, frames, u = read_whole(head, field)
            except RuntimeError:
                if not os.path.exists(a.path):
                    break  # the run ended while we read
                raise
            seen["reads"] += 1
            if frames != last:
                seen["distinct_frames"] += 1
                last = frames
                seen["last_step"] = step
                seen["deepest"] = float(min(seen["deepest"], u.min()))
                if seen["distinct_frames"] % 60 == 1:
                    print(f"step {step} (t = {t:.3f} s): deepest {u.min():+.3e} m", flush=True)
            time.sleep(1 / 120)
    except KeyboardInterrupt:
        pass
    print(json.dumps(seen))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(seen, f)


if __name__ == "__main__":
    sys.exit(main())
