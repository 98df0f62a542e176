"""Hear a struck membrane and see it: the `struck-membrane` preset stepped at
48 kHz from Python, its left channel written as a WAV file and drawn as a
spectrogram with the lattice's modes marked (docs/audio.md).

    python examples/python/spectrogram.py --out membrane.png
"""

import argparse
import wave

import numpy as np

import phyxel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="spectrogram.png", help="the picture (a .wav is written beside it)")
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--small", action="store_true", help="a short run (CI)")
    a = ap.parse_args()
    seconds = 0.25 if a.small else a.seconds

    sim = phyxel.Simulation(phyxel.Model.preset("struck-membrane"), backend="cpu")
    rate = 48000
    sound = sim.listen(n=int(seconds * rate), progress=not a.small)  # (n, 2): the preset's two points

    wav_path = a.out.rsplit(".", 1)[0] + ".wav"
    with wave.open(wav_path, "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes((np.clip(sound, -1, 1) * 32767).astype("<i2").tobytes())

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.specgram(sound[:, 0], NFFT=4096, Fs=rate, noverlap=3072, cmap="magma", vmin=-140)
    ax.set_ylim(0, 2000)
    for hz in (221.6, 350.3, 443.1, 495.3):  # `phyxel check struck-membrane`
        ax.axhline(hz, color="white", lw=0.5, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("struck-membrane: the lattice's modes (dotted), the higher ones dying first")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out} and {wav_path}")


if __name__ == "__main__":
    main()
