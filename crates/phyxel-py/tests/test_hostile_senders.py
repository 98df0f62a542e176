"""A hostile client, written as a user would write one (plain Python
sockets, nothing of phyxel's), against a running ``phyxel listen``
(docs/sources.md#on-a-show-network): each packet built to cost is refused
or truncated with a counter, the process's peak memory stays within a
stated bound of a quiet run's, and an honest sender sending meanwhile keeps
being served at its full rate."""

import json
import os
import socket
import struct
import subprocess
import threading
import time

import pytest

from test_phyxel import phyxel_bin

RATE = 250  # the honest sender's frames per second
SECONDS = 4.0
# what hostility may add to the process's peak memory: the buffers of 16
# TCP senders each one frame from complete (16 × 1 MiB), the TUIO table,
# and the allocator's slack
MEMORY_BOUND_MB = 64


def pad(b: bytes) -> bytes:
    return b + b"\0" * (4 - len(b) % 4)


def osc_message(address: str, tags: str, *args) -> bytes:
    body = b""
    for t, a in zip(tags, args):
        if t == "i":
            body += struct.pack(">i", a)
        elif t == "f":
            body += struct.pack(">f", a)
        elif t == "s":
            body += pad(a.encode())
    return pad(address.encode()) + pad(("," + tags).encode()) + body


def bundle(elements) -> bytes:
    return pad(b"#bundle") + struct.pack(">II", 0, 1) + b"".join(struct.pack(">i", len(e)) + e for e in elements)


def paper_frame(number: int, markers) -> bytes:
    """The paper's UDP frame, little-endian: flag, N, number, then id x y."""
    head = struct.pack("<IIi", 0xFFFFFFFF, len(markers), number)
    return head + b"".join(struct.pack("<iff", i, x, y) for i, x, y in markers)


def listen(stats, extra=()):
    cmd = [
        phyxel_bin(), "listen", "--udp", "127.0.0.1:0", "--osc", "127.0.0.1:0", "--tcp", "127.0.0.1:0",
        "--preset", "ripples", "--grid", "64x64", "--seconds", str(SECONDS + 2), "--silence", "0.5",
        "--stats-json", str(stats), *extra,
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    addrs = []
    for line in p.stdout:
        if line.startswith("listening: "):
            host, port = line.rsplit(" on ", 1)[1].strip().rsplit(":", 1)
            addrs.append((host, int(port)))
        if len(addrs) == 3:
            break
    assert len(addrs) == 3, "phyxel listen printed its three addresses"
    threading.Thread(target=p.stdout.read, daemon=True).start()  # drain the rest
    return p, addrs


def finish(p):
    """Wait for the process; its exit status and peak resident memory in MB."""
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, usage.ru_maxrss / 1024.0


def honest_sender(udp_addr, sent):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < SECONDS:
        s.sendto(paper_frame(n, [(1, 0.01 * (n % 100), 0.5)]), udp_addr)
        n += 1
        time.sleep(max(0.0, t0 + n / RATE - time.monotonic()))
    sent.append(n)


def hostile(udp_addr, osc_addr, tcp_addr, stop, held):
    u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # OSC bundles nested 3,000 deep
    deep = osc_message("/phyxel/frame", "i", 1)
    for _ in range(3000):
        deep = pad(b"#bundle") + struct.pack(">II", 0, 1) + struct.pack(">i", len(deep)) + deep
    # a bundle of 1,200 parameter changes (live parameters are off here)
    params = bundle([osc_message("/phyxel/param/ground/viscosity", "f", 0.5)] * 1200)
    # a bundle of 1,500 markers in one frame
    markers = bundle([osc_message("/phyxel/frame", "i", 7)] + [osc_message("/phyxel/marker", "iff", i, 0.5, 0.5) for i in range(1500)])
    # TUIO: an alive list of 12,000 ids (what fits a datagram), then cursors set and never said alive
    alive = bundle([osc_message("/tuio/2Dcur", "s" + "i" * 12000, "alive", *range(12000))])
    sets = [
        bundle([osc_message("/tuio/2Dcur", "siff", "set", 100_000 + k * 1000 + i, 0.5, 0.5) for i in range(1000)])
        for k in range(70)
    ]
    # the paper's frame declaring 10⁹ markers
    huge = struct.pack("<IIi", 0xFFFFFFFF, 10**9, 1) + b"\0" * 120
    # TCP: 20 senders that each send a header declaring 65,536 markers, all
    # of the frame but its last bytes, then stall (the reader must hold it)
    almost = struct.pack("<IIi", 0xFFFFFFFF, 65536, 0) + b"\0" * (65536 * 12 - 100)
    for _ in range(20):
        c = socket.create_connection(tcp_addr)
        c.setblocking(False)
        try:
            c.send(almost)  # as much as the kernel takes: a refused one takes less
        except BlockingIOError:
            pass
        held.append(c)
    u.sendto(alive, osc_addr)
    # one packet every 5 ms: the receive buffer takes them all, so each is
    # read and refused by phyxel rather than dropped by the kernel
    rounds = 0
    while not stop.is_set():
        for b in [deep, params, markers, *sets[rounds % 7 * 10:rounds % 7 * 10 + 10]]:
            u.sendto(b, osc_addr)
            u.sendto(huge, udp_addr)
            time.sleep(0.005)
        rounds += 1


def run(tmp_path, name, with_hostility):
    stats = tmp_path / f"{name}.json"
    p, (udp_addr, osc_addr, tcp_addr) = listen(stats)
    sent, held, stop = [], [], threading.Event()
    h = threading.Thread(target=hostile, args=(udp_addr, osc_addr, tcp_addr, stop, held))
    if with_hostility:
        h.start()
    honest = threading.Thread(target=honest_sender, args=(udp_addr, sent))
    honest.start()
    honest.join()
    stop.set()
    if with_hostility:
        h.join()
    code, peak = finish(p)
    for c in held:
        c.close()
    assert code == 0
    return json.loads(stats.read_text()), sent[0], peak


def test_hostile_senders_are_refused_with_counters_memory_bounded_and_the_honest_sender_served(tmp_path):
    quiet, _, quiet_peak = run(tmp_path, "quiet", False)
    s, sent, peak = run(tmp_path, "hostile", True)
    udp, osc, tcp = s["sources"]
    # the honest sender, served at its full rate throughout
    assert udp["received"] >= 0.95 * sent, (udp, sent)
    assert udp["lost"] <= 0.05 * sent, udp
    # each hostile kind refused, with its counter
    assert udp["invalid_by_reason"].get("length_mismatch", 0) > 0, udp
    assert osc["invalid_by_reason"].get("too_deep", 0) > 0, osc
    assert osc["invalid_by_reason"].get("too_many", 0) > 0, osc
    assert osc["params_refused"] > 0 and osc["params_applied"] == 0, osc
    assert s["parameters"]["ground.viscosity"] == quiet["parameters"]["ground.viscosity"], "the model did not change"
    assert tcp["connections_refused"] >= 4, tcp
    assert tcp["received"] == 0, tcp
    # memory: within the bound of a quiet run's peak
    print(f"peak RSS: quiet {quiet_peak:.1f} MB, under hostile senders {peak:.1f} MB; honest frames {udp['received']} of {sent}, "
          f"{udp['lost']} lost; OSC refused {osc['invalid_by_reason']}, {osc['params_refused']} parameters; "
          f"TCP {tcp['connections_refused']} connections refused")
    assert peak <= quiet_peak + MEMORY_BOUND_MB, (quiet_peak, peak)


def test_a_gms_file_whose_chunks_declare_more_than_it_holds_is_refused_in_bounded_memory(tmp_path):
    f = tmp_path / "liar.gms"
    # FORM, then a CHAN chunk that declares 4 GB
    f.write_bytes(b"FORM" + struct.pack(">I", 24) + b"GMS " + b"CHAN" + struct.pack(">I", 0xFFFFFFF0) + b"\0" * 8)
    p = subprocess.Popen(
        [phyxel_bin(), "run", "--markers", str(f), "--steps", "5", "--grid", "32x32"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    err = p.stderr.read()
    code, peak = finish(p)
    assert code != 0 and "liar.gms: byte 16" in err and "past the end" in err, err
    assert peak < 200, f"{peak:.0f} MB to refuse a 28-byte file"
