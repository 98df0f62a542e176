"""Python's column of the conformance table (crates/phyxel-cli/tests/conformance/,
docs/session.md#one-table-every-front-end): run one case as a Python user
would, print what happened as JSON. The case comes as JSON in argv[1]; the
report's fields are the table's (null where Python offers nothing)."""
import json
import socket
import struct
import sys
import time

import phyxel


def osc_message(address: str, value: float) -> bytes:
    """An OSC message with one float, as Pd or Max sends it (written here, not phyxel's encoder)."""

    def pad(b: bytes) -> bytes:
        return b + b"\0" * (4 - len(b) % 4)

    return pad(address.encode()) + pad(b",f") + struct.pack(">f", value)


def osc_marker_bundle(at, stiff=False) -> bytes:
    """One marker (id 7) as an OSC bundle: /phyxel/frame 1, /phyxel/marker 7 x y z
    (and, with `stiff`, marker 8 there too with its own stiffness of 1e12 N/m)."""

    def pad(b: bytes) -> bytes:
        return b + b"\0" * (4 - len(b) % 4)

    frame = pad(b"/phyxel/frame") + pad(b",i") + struct.pack(">i", 1)
    marker = pad(b"/phyxel/marker") + pad(b",ifff") + struct.pack(">ifff", 7, *at)
    parts = [frame, marker]
    if stiff:
        parts.append(pad(b"/phyxel/marker") + pad(b",ifffsf") + struct.pack(">ifff", 8, *at) + pad(b"stiffness") + struct.pack(">f", 1e12))
    elements = b"".join(struct.pack(">i", len(m)) + m for m in parts)
    return pad(b"#bundle") + struct.pack(">II", 0, 1) + elements


def ids(s) -> list:
    return [int(row[0]) for row in s.markers]


def main() -> None:
    case = json.loads(sys.argv[1])
    fields = (
        "open_refused", "backend", "params", "refused", "frames", "steps", "max_abs_u", "auto_range", "held", "after",
        "key", "not_allowed",
    )
    report = {k: None for k in fields}
    try:
        if case["model_file"]:
            model = phyxel.Model.from_toml(case["model_file"])
        else:
            model = phyxel.Model.preset(case["preset"]).resized(*case["grid"])
    except ValueError as e:
        report["open_refused"] = str(e)
        print(json.dumps(report))
        return
    s = phyxel.Simulation(model, backend=case["backend"])
    # the sources first (they replace the preset's own before the first step), then the local edits
    keys = []
    if case["osc"]:
        for _ in range(1 + case["remove_first"]):
            keys.append(
                s.add_source("osc", "127.0.0.1:0", silence=case["silence"], allow=case["allow"], params=case["live_params"])
            )
    refused = []
    for name, value in case["local"]:
        try:
            s.set(name, value)
        except ValueError as e:
            refused.append(str(e))
    if case["osc"]:
        host, port = s.last_source_address.rsplit(":", 1)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for name, value in case["remote"]:
            tx.sendto(osc_message("/phyxel/param/" + name.replace(".", "/"), value), (host, int(port)))
        # each change is counted by the source (applied or refused), then taken between two steps:
        # step until the applied ones show (at most the case's steps), or 10 s
        t = time.monotonic()
        while time.monotonic() - t < 10:
            st = s.source_stats(keys[-1])
            if st["params_applied"] + st["params_refused"] >= len(case["remote"]):
                break
            time.sleep(0.002)
        applied = s.source_stats(keys[-1])["params_applied"] > 0
        while applied and any(s.get(n) != v for n, v in case["remote"]) and time.monotonic() - t < 10:
            if s.steps < case["steps"]:
                s.step(1)
            time.sleep(0.002)
        if case["stranger"]:
            # a frame of one marker (id 9) from another address of the loopback network
            stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            stranger.bind(("127.0.0.2", 0))
            blob = struct.pack(">iff", 9, 1.0, 1.0)
            packet = b"/phyxel/markers\0" + b",b\0\0" + struct.pack(">i", len(blob)) + blob
            stranger.sendto(packet, (host, int(port)))
            t = time.monotonic()
            while not s.source_stats(keys[-1])["not_allowed"] and not s.source_stats(keys[-1])["received"] and time.monotonic() - t < 10:
                time.sleep(0.002)
        if case["marker"]:
            tx.sendto(osc_marker_bundle(case["marker"], case["stiff_marker"]), (host, int(port)))
            t = time.monotonic()
            while not ids(s) and time.monotonic() - t < 10:
                s.step(1)
                time.sleep(0.001)
            report.update(held=ids(s), key=keys[-1])
            t = time.monotonic()
            while time.monotonic() - t < case["quiet"]:
                s.step(1)
                time.sleep(0.001)
            if case["reset"]:
                s.reset()
            if case["remove_first"]:
                s.remove_source(keys[0])
    s.step(max(case["steps"] - s.steps, 0) if not case["marker"] else case["steps"])
    if case["marker"]:
        report["after"] = ids(s)
    names = [n for n, _ in case["local"]] + [n for n, _ in case["remote"]]
    u = s.deformation
    backend = s.backend.split(" ")[0]
    if case["osc"]:
        report["not_allowed"] = s.source_stats(keys[-1])["not_allowed"]
    report.update(
        backend=backend,
        params={n: s.get(n) for n in names},
        refused=refused,
        steps=s.steps,
        max_abs_u=float(abs(u).max()),
        auto_range=s.auto_range,
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
