#!/usr/bin/env python3
"""Receive what phyxel's coat sends back over OSC (docs/output.md#live-output).

    phyxel listen --upstream smoke --osc-out 127.0.0.1:9100 --osc-heights 64x64
    python3 examples/receivers/osc_receiver.py --port 9100

Each output tick is one bundle: /phyxel/out/frame i, then per marker
/phyxel/out/marker i f f i f (id, force N, depth m, contacts, area m²),
then /phyxel/out/heights i i f f b (width, height, lo, hi, blob) when asked.
Needs python-osc (pip install python-osc) and NumPy.
"""
import argparse
import json
import socket
import sys
import time

import numpy as np
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import BlockingOSCUDPServer


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=9100)
    ap.add_argument("--seconds", type=float, default=None, help="stop after S seconds (default: Ctrl-C)")
    ap.add_argument("--json", help="write the counts as JSON into FILE at the end")
    a = ap.parse_args()

    counts = {"frames": 0, "markers": 0, "heights": 0, "first_frame": None, "last_frame": None,
              "largest_force": 0.0, "heights_size": None}

    def frame(_addr, i):
        counts["frames"] += 1
        counts["first_frame"] = i if counts["first_frame"] is None else counts["first_frame"]
        counts["last_frame"] = i

    def marker(_addr, mid, force, depth, contacts, area):
        counts["markers"] += 1
        counts["largest_force"] = max(counts["largest_force"], abs(force))

    def heights(_addr, w, h, lo, hi, blob):
        n = w * h
        if len(blob) == 4 * n:
            u = np.frombuffer(blob, dtype="<f4").reshape(h, w)
        elif len(blob) == 2 * n:
            u = lo + np.frombuffer(blob, dtype="<u2").reshape(h, w).astype(np.float32) * ((hi - lo) / 65535.0)
        else:
            print(f"heights: a blob of {len(blob)} bytes is not {w}×{h} f32 or u16", file=sys.stderr)
            return
        counts["heights"] += 1
        counts["heights_size"] = [w, h]
        if counts["heights"] % 60 == 1:
            print(f"heights {w}×{h}: deepest {u.min():+.3e} m, highest {u.max():+.3e} m")

    d = Dispatcher()
    d.map("/phyxel/out/frame", frame)
    d.map("/phyxel/out/marker", marker)
    d.map("/phyxel/out/heights", heights)
    server = BlockingOSCUDPServer((a.host, a.port), d)
    # a bundle with a field is up to 64 KB: socketserver reads 8 KB by default
    server.max_packet_size = 65536
    # room for a burst while Python parses a large bundle
    server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    server.timeout = 0.2
    print(f"listening for /phyxel/out/* on {a.host}:{a.port}", flush=True)
    start = time.monotonic()
    try:
        while a.seconds is None or time.monotonic() - start < a.seconds:
            server.handle_request()
    except KeyboardInterrupt:
        pass
    print(json.dumps(counts))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(counts, f)


if __name__ == "__main__":
    main()
