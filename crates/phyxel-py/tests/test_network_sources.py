"""Network sources from Python, as a show's operator sets them up
(docs/sources.md#on-a-show-network): an allow list on every kind, tried
from two loopback addresses (127.0.0.1 allowed, 127.0.0.2 not); live
parameters only where enabled; the counters read back."""

import socket
import struct
import time

import pytest

import phyxel


def pad(b: bytes) -> bytes:
    return b + b"\0" * (4 - len(b) % 4)


def osc(address: str, tags: str, *args) -> bytes:
    body = b"".join(struct.pack(">i", a) if t == "i" else struct.pack(">f", a) if t == "f" else pad(a.encode()) for t, a in zip(tags, args))
    return pad(address.encode()) + pad(("," + tags).encode()) + body


def bundle(*elements) -> bytes:
    return pad(b"#bundle") + struct.pack(">II", 0, 1) + b"".join(struct.pack(">i", len(e)) + e for e in elements)


def paper_frame(number, marker_id, x, y) -> bytes:
    return struct.pack("<IIiiff", 0xFFFFFFFF, 1, number, marker_id, x, y)


FRAMES = {
    "udp": paper_frame(1, 7, 0.5, 0.5),
    "osc": bundle(osc("/phyxel/frame", "i", 1), osc("/phyxel/marker", "iff", 7, 0.5, 0.5)),
    "tuio": bundle(osc("/tuio/2Dcur", "si", "alive", 7), osc("/tuio/2Dcur", "siff", "set", 7, 0.5, 0.5), osc("/tuio/2Dcur", "si", "fseq", 1)),
    "tcp": paper_frame(1, 7, 0.5, 0.5),
}


def send_from(host: str, kind: str, to: str):
    h, port = to.rsplit(":", 1)
    if kind == "tcp":
        c = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        c.bind((host, 0))
        c.connect((h, int(port)))
        c.sendall(FRAMES[kind])
        return c
    u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    u.bind((host, 0))
    u.sendto(FRAMES[kind], (h, int(port)))
    return u


def wait(cond, s, what):
    t = time.monotonic()
    while not cond() and time.monotonic() - t < 10:
        s.step(1)
        time.sleep(0.002)
    assert cond(), what


@pytest.mark.parametrize("kind", ["udp", "osc", "tuio", "tcp"])
def test_a_sender_outside_the_allow_list_moves_nothing_and_is_counted(kind):
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32), own_source=False)
    transport = "osc" if kind == "tuio" else kind
    k = s.add_source(transport, "127.0.0.1:0", allow=["127.0.0.1"], silence=0)
    assert "this machine only" in s.last_source_exposure and "from 127.0.0.1" in s.last_source_exposure
    stranger = send_from("127.0.0.2", kind, s.last_source_address)
    wait(lambda: s.source_stats(k)["not_allowed"] == 1, s, "the stranger is counted")
    s.step(5)
    assert len(s.markers) == 0 and s.source_stats(k)["received"] == 0
    assert "127.0.0.2" in s.source_stats(k)["last_warning"]
    friend = send_from("127.0.0.1", kind, s.last_source_address)
    wait(lambda: len(s.markers) == 1, s, "the allowed sender's marker presses")
    stranger.close()
    friend.close()


def test_live_parameters_count_only_where_the_source_takes_them():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32), own_source=False)
    before = s.get("ground.viscosity")
    off = s.add_source("osc", "127.0.0.1:0")
    assert "live parameters off" in s.last_source_exposure
    u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    h, p = s.last_source_address.rsplit(":", 1)
    u.sendto(osc("/phyxel/param/ground/viscosity", "f", 0.5), (h, int(p)))
    wait(lambda: s.source_stats(off)["params_refused"] == 1, s, "refused")
    assert s.get("ground.viscosity") == before
    assert "--live-params" in s.source_stats(off)["last_warning"]
    on = s.add_source("osc", "127.0.0.1:0", params=True)
    h, p = s.last_source_address.rsplit(":", 1)
    u.sendto(osc("/phyxel/param/ground/viscosity", "f", 0.5), (h, int(p)))
    wait(lambda: s.get("ground.viscosity") == 0.5, s, "applied")
    assert s.source_stats(on)["params_applied"] == 1


def test_bad_allow_lists_and_switches_are_refused_by_name():
    s = phyxel.Simulation(phyxel.Model.preset("ripples").resized(32, 32), own_source=False)
    with pytest.raises(ValueError, match="10.0.0.0/99"):
        s.add_source("udp", "127.0.0.1:0", allow=["10.0.0.0/99"])
    with pytest.raises(ValueError, match="only over OSC"):
        s.add_source("udp", "127.0.0.1:0", params=True)
    with pytest.raises(ValueError, match="network sources"):
        s.add_source("paths", allow=["127.0.0.1"])
    assert s.source_stats(12345) is None
