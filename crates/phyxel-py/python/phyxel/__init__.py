"""phyxel — the Dynamic Particle Coating Method from Python.

A DPCM is a grid of *phyxels*, masses that move along the plane's normal,
tied to the ground and to their neighbours, engraved by moving *markers*
(Sillam, Evrard & Luciani, 2007). This package is phyxel's Rust engine —
the same kernels, the same session as the ``phyxel`` command — driven from
NumPy::

    import phyxel
    sim = phyxel.Simulation(phyxel.Model.preset("ripples"))   # its own scripted markers run
    sim.step(1000)
    u = sim.deformation              # float32 (H, W), z − L0

The reference is docs/python.md in the repository.
"""

from __future__ import annotations

import json as _json
import operator as _operator
import os as _os
import stat as _stat
import struct as _struct
import sys as _sys
import tempfile as _tempfile
import zlib as _zlib
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np


def _quiet_wayland_probe() -> None:
    """Without XDG_RUNTIME_DIR (a headless machine, a container), the Vulkan
    driver prints "error: XDG_RUNTIME_DIR is invalid" each time a GPU is
    looked for (its Wayland probe), which reads like a failure of phyxel's.
    With no Wayland display there is nothing to find: point the variable at
    a private folder of this user's, as the `phyxel` command does."""
    if _os.name != "posix" or _os.environ.get("XDG_RUNTIME_DIR") or _os.environ.get("WAYLAND_DISPLAY"):
        return
    d = _os.path.join(_tempfile.gettempdir(), f"phyxel-runtime-{_os.getuid()}")
    try:
        _os.makedirs(d, mode=0o700, exist_ok=True)
        st = _os.lstat(d)
    except OSError:
        return
    if _stat.S_ISDIR(st.st_mode) and st.st_uid == _os.getuid() and st.st_mode & 0o077 == 0:
        _os.environ["XDG_RUNTIME_DIR"] = d


_quiet_wayland_probe()

from . import _phyxel  # noqa: E402  (after the probe: the native module may look for a GPU)
from ._phyxel import Diverged, Model, Video, __version__, live_parameters, presets, scenes  # noqa: E402
from . import upstream  # noqa: E402

__all__ = [
    "__version__",
    "Model",
    "Simulation",
    "Video",
    "Diverged",
    "presets",
    "scenes",
    "live_parameters",
    "markers",
    "render",
    "upstream",
]

#: The columns of a marker array, in the order the engine takes them.
MARKER_FIELDS = ("id", "x", "y", "z", "radius", "stiffness", "viscosity", "flattening")


def _count(n: Any) -> int:
    """A number of steps: an integer (Python's or NumPy's), as an index is;
    ``"3"`` or ``1.7`` is a ``TypeError``, not 3 steps or 1."""
    try:
        return _operator.index(n)
    except TypeError:
        raise TypeError(f"n must be an integer number of steps, got {type(n).__name__} {n!r}") from None


def _rows(data: Any) -> np.ndarray:
    return markers(data)


def _as_is(a: Any) -> bool:
    """Whether a marker array goes to the engine as it is: float64 (N, 3|4|8)."""
    return type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 2 and a.shape[1] in (3, 4, 8)


def markers(data: Any) -> np.ndarray:
    """Marker rows as the engine takes them: an ``(N, 8)`` float64 array of
    ``id, x, y, z, radius, stiffness, viscosity, flattening`` (NaN: not given).

    ``data`` may be an ``(N, 3)`` array of ``id, x, y`` (2D markers, which
    take the model's marker height), ``(N, 4)`` with ``z`` (3D markers),
    ``(N, 8)`` as above, or a structured array with fields ``id``, ``x``,
    ``y`` and any of ``z``, ``radius``, ``stiffness``, ``viscosity``,
    ``flattening`` — each marker's own parameters, over the model's.
    """
    a = np.asarray(data)
    if a.dtype.names is not None:
        names = a.dtype.names
        missing = [f for f in ("id", "x", "y") if f not in names]
        if missing:
            raise ValueError(f"markers: a structured array needs the fields id, x, y; missing {', '.join(missing)}")
        unknown = [f for f in names if f not in MARKER_FIELDS]
        if unknown:
            raise ValueError(f"markers: unknown field(s) {', '.join(unknown)}; the fields are {', '.join(MARKER_FIELDS)}")
        a = a.reshape(-1)
        complex_fields = [f for f in names if np.iscomplexobj(a[f])]
        if complex_fields:
            raise ValueError(f"markers: expected real numbers, got complex ones in {', '.join(complex_fields)}")
        out = np.full((a.shape[0], 8), np.nan)
        for k, f in enumerate(MARKER_FIELDS):
            if f in names:
                out[:, k] = a[f]
        return out
    if a.size == 0:
        return np.zeros((0, 8))
    if a.ndim == 1 and a.shape[0] in (3, 4, 8):
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.shape[1] not in (3, 4, 8):
        raise ValueError(
            f"markers: expected an (N, 3) array of id, x, y, an (N, 4) one with z, (N, 8), "
            f"or a structured array; got shape {a.shape}"
        )
    if np.iscomplexobj(a):
        raise ValueError(f"markers: expected real numbers, got complex ones (dtype {a.dtype})")
    if not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_):
        raise ValueError(f"markers: expected numbers, got dtype {a.dtype}")
    out = np.full((a.shape[0], 8), np.nan)
    out[:, : a.shape[1]] = a
    return out


class Simulation:
    """A running model: its phyxels, its marker sources, its backend.

    ``backend`` is ``"auto"`` (a hardware GPU if there is one, else the CPU),
    ``"cpu"`` or ``"gpu"`` (a software one, Mesa's llvmpipe, included);
    ``threads`` the CPU backend's worker threads (default: all cores). An
    unstable model is refused (``ValueError`` naming the parameter to lower)
    unless ``force=True``.

    A preset moves by itself, as in ``phyxel run`` and the app: its own
    markers (its upstream scene, or its scripted paths) run unless other
    markers come before the first step — ``markers=`` given to the first
    :meth:`step`, or an :meth:`add_source` — which then replace them.
    ``own_source=False`` starts with none.
    """

    #: The address the last network source added listens on (None before one).
    last_source_address: Optional[str] = None
    #: Who can reach that source, whom it takes input from, whether its live parameters count.
    last_source_exposure: Optional[str] = None

    def __new__(cls, model: Model = None, *args: Any, **kwargs: Any):
        # a volume (size = [W, H, D]) is simulated by a Volume, a Simulation too
        if cls is Simulation and isinstance(model, Model) and model.depth is not None:
            cls = Volume
        return super().__new__(cls)

    def __init__(
        self,
        model: Model,
        backend: str = "auto",
        threads: Optional[int] = None,
        force: bool = False,
        own_source: bool = True,
    ):
        if not isinstance(model, Model):
            raise TypeError(f"Simulation takes a phyxel.Model, got {type(model).__name__}")
        self._native = _phyxel.NativeSimulation(model, backend, threads, force, own_source)

    # -- stepping ---------------------------------------------------------

    def step(self, n: int = 1, markers: Any = None, progress: Union[bool, Callable[[int, int], None], None] = None) -> int:
        """Take ``n`` steps; the number of steps taken since the rest state.

        ``markers`` (see :func:`phyxel.markers`) are held for these steps and
        the next, until given again; or, as an ``(n, N, columns)`` array or a
        list of ``n`` marker arrays, one set per step (the last held after
        them). The sources added with :meth:`add_source` join them. The GIL is
        released while stepping, in chunks of about 0.1 s: Ctrl-C stops
        between two (``KeyboardInterrupt``, the steps taken are kept), other
        threads may use the simulation between two (docs/python.md#threads),
        and ``progress`` — a callback ``progress(done, n)``, or ``True`` for
        a bar — is called after each.
        A non-finite height raises :class:`Diverged`.
        """
        n = _count(n)
        if n < 0:
            raise ValueError(f"n must be ≥ 0, got {n}")
        rows = frames = None
        if markers is None:
            pass
        elif _as_is(markers):
            rows = markers  # as the engine takes it: no conversion (the per-step path)
        elif (isinstance(markers, np.ndarray) and markers.dtype.names is None and markers.ndim == 3) or (
            isinstance(markers, (list, tuple)) and markers and all(
                isinstance(f, np.ndarray) and (f.ndim == 2 or f.dtype.names is not None) for f in markers)
        ):
            # one frame of markers per step
            if len(markers) != n:
                raise ValueError(f"markers: {len(markers)} frames for {n} steps (one frame per step)")
            frames = [f if _as_is(f) else _rows(f) for f in markers]
        else:
            rows = _rows(markers)
        return _with_progress(n, progress, lambda cb: self._native.step(n, rows, cb, frames))

    def add_source(
        self,
        kind: str,
        name: Optional[str] = None,
        looped: bool = False,
        interpolate: bool = True,
        silence: Optional[float] = None,
        allow: Optional[Sequence[str]] = None,
        params: bool = False,
    ) -> int:
        """Start a marker source; its key (for :meth:`remove_source`).

        ``"own"``: the model's own markers, whichever it has (its upstream
        scene, or its scripted paths; refused for a model with neither);
        ``"paths"``: the preset's scripted paths (refused, saying what the
        preset has instead, where it has none); ``"upstream"``: a scene
        (``name``: ``"smoke"``, ``"boats"``, … or a scene file) stepped with
        the simulation; ``"file"``: a ``.gms`` or ``.csv`` motion file
        (``name``: its path); ``"udp"``, ``"osc"``, ``"tcp"``: a live network
        source (``name``: the address, ``":9000"``, ``"127.0.0.1:0"``). Each
        source starts on its own clock, at its beginning. A network source
        lets a silent sender's markers go after ``silence`` seconds (``None``:
        the default, 1 s; 0: hold the last frame through any silence).

        ``allow``: the only senders a network source takes input from —
        addresses, networks or host names (``["127.0.0.1",
        "192.168.10.0/24"]``); the rest is dropped and counted
        (``source_stats(key)["not_allowed"]``). ``params=True`` lets an OSC
        source's ``/phyxel/param/…`` change the model (off by default).
        :attr:`last_source_exposure` says who can reach the source.
        """
        if isinstance(allow, str):
            allow = [allow]
        key, local, exposure = self._native.add_source(
            kind, name, looped, interpolate, silence, None if allow is None else [str(a) for a in allow], bool(params)
        )
        if local is not None:
            self.last_source_address = local
            self.last_source_exposure = exposure
        return key

    def source_stats(self, key: int) -> Optional[dict]:
        """A network source's counters (frames received and taken, invalid by
        reason, ``not_allowed``, parameters applied and refused, the last
        warning), as ``phyxel listen --stats-json`` writes them; None for
        other kinds or a key no source holds."""
        text = self._native.source_stats(key)
        return None if text is None else _json.loads(text)

    def remove_source(self, key: int) -> bool:
        """Stop the source under ``key``; False if there was none."""
        return self._native.remove_source(key)

    def add_output(
        self,
        kind: str,
        address: str,
        rate: float = 60.0,
        heights: Optional[Tuple[int, int]] = None,
        sample: str = "f32",
    ) -> int:
        """Send what the coat does to other programs while it runs; the
        output's index (for :meth:`remove_output`).

        ``"osc"``: OSC bundles to ``address`` (``"127.0.0.1:9100"``), with
        the field downsampled to ``heights = (w, h)`` if given, as ``"f32"``
        or ``"u16"``; ``"udp"``, ``"tcp"``: forces frames; ``"shm"``: the
        field in a shared-memory file (a bare name goes in ``/dev/shm``;
        ``heights`` downsamples). ``rate``: ticks per second of model time.
        Formats: docs/output.md#live-output.
        """
        return self._native.add_output(kind, address, float(rate), heights, sample)

    def remove_output(self, index: int) -> bool:
        """Stop the output at ``index``; False if there was none."""
        return self._native.remove_output(index)

    def outputs(self) -> List[Dict[str, Any]]:
        """Each output and what it did: ``what``, ``sent``, ``dropped``,
        ``errors``, ``last_error``, and ``file`` for a shared-memory one."""
        keys = ("what", "sent", "dropped", "errors", "last_error", "file")
        return [dict(zip(keys, o)) for o in self._native.outputs()]

    def listen(
        self,
        points: Any = None,
        quantity: str = "displacement",
        n: int = 48000,
        gain: float = 1.0,
        channels: Optional[int] = None,
        markers: Any = None,
        progress: Union[bool, Callable[[int, int], None], None] = None,
    ) -> np.ndarray:
        """Take ``n`` steps and hear them: an ``(n, channels)`` float32 array, a
        sample a step (docs/audio.md).

        ``points`` are where to listen: ``(i, j)`` phyxels (their
        ``quantity``: ``"displacement"`` or ``"velocity"``, DC-blocked),
        ``{"marker": id}`` for a marker's contact force, or dicts with the
        model's keys (``phyxel``, ``marker``, ``quantity``, ``gain``,
        ``channel``); ``None``: the model's ``[[audio.listen]]``. Each is
        multiplied by ``gain`` and goes to its ``channel`` (every channel when
        none). Calling again with the same points goes on where the last call
        stopped. While listening, :meth:`step` takes one step at a time too
        (what it hears is not kept); :meth:`stop_listening` ends it.
        ``markers`` are held as for :meth:`step`.
        """
        n = _count(n)
        if n < 0:
            raise ValueError(f"n must be ≥ 0, got {n}")
        specs = None
        if points is not None:
            if isinstance(points, (tuple, dict)) and not (isinstance(points, tuple) and points and isinstance(points[0], (tuple, list, dict))):
                points = [points]
            specs = []
            for k, p in enumerate(points):
                if isinstance(p, dict):
                    q = p.get("quantity", "force" if "marker" in p else quantity)
                    g = float(p.get("gain", gain))
                    c = p.get("channel")
                    if "marker" in p:
                        specs.append((-1, int(p["marker"]), q, g, c))
                    elif "phyxel" in p:
                        i, j = p["phyxel"]
                        specs.append((int(i), int(j), q, g, c))
                    else:
                        raise ValueError(f"points[{k}]: a dict needs `phyxel` or `marker`")
                else:
                    i, j = p
                    specs.append((_count(i), _count(j), quantity, float(gain), None))
        if markers is not None:
            self.step(0, markers=markers)
        return _with_progress(n, progress, lambda cb: self._native.listen(n, specs, channels, cb))

    def stop_listening(self) -> None:
        """Stop hearing the steps (:meth:`listen`): steps batch again."""
        self._native.stop_listening()

    def track_reactions(self, on: bool = True) -> None:
        """Compute what each marker feels after every call to :meth:`step`
        (outputs and coupled scenes turn it on by themselves)."""
        self._native.track_reactions(bool(on))

    def reactions(self) -> np.ndarray:
        """What each marker felt in the last step: rows of (id, force in N
        — positive up —, deepest penetration in m, contacts), in id order;
        empty unless reactions are tracked (docs/model.md#what-a-marker-feels)."""
        return self._native.reactions()

    def set(self, name: str, value: float) -> None:
        """Change a live parameter (``phyxel.live_parameters()``), between two
        steps. Refused (``ValueError``) when unknown, out of range or when it
        would make the model unstable — the simulation keeps the old value."""
        self._native.set(name, float(value))

    def get(self, name: str) -> float:
        """A live parameter's value in the running model, with the changes of
        :meth:`set` and of the sources' ``/phyxel/param`` messages."""
        return self._native.get(name)

    def reset(self) -> None:
        """Back to the rest state (``z = L = L0``, no velocity), time 0."""
        self._native.reset()

    def set_heights(self, z: Any) -> None:
        """Start from the heights ``z`` (an (H, W) array, world units) at
        rest — no velocity. The rest lengths, the markers and the step count
        stay (a plastic ground then springs back toward its rest lengths
        unless ``z`` is within its threshold of them)."""
        z = np.ascontiguousarray(z, dtype=np.float32)
        w, h = self.grid
        if z.shape != (h, w):
            raise ValueError(f"heights: expected an (H, W) = ({h}, {w}) array, got shape {z.shape}")
        self._native.set_heights(z)

    # -- the state --------------------------------------------------------

    @property
    def heights(self) -> np.ndarray:
        """Heights ``z`` (H, W), float32. On the CPU backend, a read-only view
        of the simulation's own state, no copy: valid until the next step
        (then it shows another step's buffer); ``.copy()`` it to keep it.
        Copied from the GPU on the GPU backend."""
        return self._native.heights

    @property
    def rest_lengths(self) -> np.ndarray:
        """Rest lengths ``L`` (H, W), float32: the plastic memory. A view on the CPU, as :attr:`heights`."""
        return self._native.rest_lengths

    @property
    def deformation(self) -> np.ndarray:
        """Deformation ``u = z − L0`` (H, W), float32, a new array: what the pictures show."""
        return self._native.deformation

    @property
    def velocity(self) -> np.ndarray:
        """Velocity ``Δz = z[n] − z[n−1]`` per step (H, W), float32, a new array."""
        return self._native.velocity

    @property
    def markers(self) -> np.ndarray:
        """The markers of the last step, ``(N, 4)``: id, x, y, z (NaN for a 2D marker)."""
        return self._native.markers()

    @property
    def steps(self) -> int:
        return self._native.steps

    @property
    def auto_range(self) -> Optional[float]:
        """The automatic range of pictures, as every front end has it: ±1.5 ×
        the 99.5th percentile of |u| of the first moving field the session
        looked at (every 0.5 s of model time), grown when the field outgrows
        it by a quarter; ``None`` before. For ``imshow(vmin=-r, vmax=r)``."""
        return self._native.auto_range

    @property
    def time(self) -> float:
        """Model time, seconds."""
        return self._native.time

    @property
    def grid(self) -> Tuple[int, int]:
        """``(width, height)`` in phyxels; arrays are ``(height, width)``, row j north of row j − 1."""
        return self._native.grid

    @property
    def backend(self) -> str:
        return self._native.backend

    @property
    def model(self) -> Model:
        """The model with every live change."""
        return self._native.model

    # -- pictures ---------------------------------------------------------

    def render(
        self,
        mode: Optional[str] = None,
        size: Tuple[int, int] = (640, 480),
        colormap: Optional[str] = None,
        range: Optional[float] = None,
    ) -> np.ndarray:
        """The present state as a picture: RGBA uint8 ``(height, width, 4)``.

        ``mode``: ``"colormap"``, ``"bump"``, ``"water"`` or ``"displacement"``
        (default: the preset's); ``colormap``: ``"pinscreen"``, ``"grey"``,
        ``"viridis"``, ``"magma"``, ``"diverging"``; ``range``: ±A shown
        (default: the preset's, else found from the first field that moves).
        Drawn on a GPU — Mesa's software one will do.
        """
        return self._native.render(mode, tuple(size), colormap, range)

    # -- its life ----------------------------------------------------------

    def close(self) -> None:
        """Stop every source and live output now — their ports closed, shared
        memory unmapped — rather than when the object is collected. The state
        stays readable; a later :meth:`add_source` or ``markers=`` works."""
        self._native.close()

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _repr_png_(self) -> Optional[bytes]:
        """The coat as a notebook shows it: :meth:`render` at 480 × 480, as a
        PNG (None where no GPU, not even a software one, can draw)."""
        try:
            rgba = self.render(size=(480, 480))
        except (ValueError, TypeError):  # no adapter; a volume draws no picture yet
            return None
        return _png(rgba)

    def __repr__(self) -> str:
        w, h = self.grid
        return f"Simulation({self.model.name!r}, {w}×{h} phyxels, {self.backend}, step {self.steps})"



class Volume(Simulation):
    """A running volume, the 3D DPCM (docs/model.md#volumes-the-3d-dpcm):
    what ``Simulation(model)`` makes of a model whose grid has a depth
    (``size = [W, H, D]``). It steps as a coat does — its own markers
    unless others come first, ``markers=`` held between steps, sources by
    :meth:`add_source` — and its state is a block of 3-vectors:
    :attr:`displacement` and :attr:`rest` are ``(D, H, W, 3)`` float32
    arrays (layer 0 at the bottom, the top layer in the plane). Markers are
    ``(N, 4)`` rows ``id, x, y, z`` (or 8 columns, as for a coat). It runs on
    the CPU; what only a coat has (heights, pictures, live outputs and
    parameters) raises ``TypeError``.
    """

    def __init__(
        self,
        model: Model,
        backend: str = "auto",
        threads: Optional[int] = None,
        force: bool = False,
        own_source: bool = True,
    ):
        if not isinstance(model, Model):
            raise TypeError(f"Volume takes a phyxel.Model, got {type(model).__name__}")
        self._native = _phyxel.NativeVolume(model, backend, threads, force, own_source)
        self._model = model

    def step(self, n: int = 1, markers: Any = None, progress: Union[bool, Callable[[int, int], None], None] = None) -> int:
        """Take ``n`` steps, ``markers`` (see :func:`phyxel.markers`) held for
        them and after; the steps taken since the rest state. A non-finite
        displacement raises :class:`Diverged` (with ``step``, ``i``, ``j``, ``k``)."""
        n = _count(n)
        if n < 0:
            raise ValueError(f"n must be ≥ 0, got {n}")
        rows = None if markers is None else (markers if _as_is(markers) else _rows(markers))
        return _with_progress(n, progress, lambda cb: self._native.step(n, rows, cb))

    def reset(self) -> None:
        """Back to the rest state, time 0; the markers given are forgotten."""
        self._native.reset()

    def reactions(self) -> np.ndarray:
        """What each marker felt in the last step: rows of (id, fx, fy, fz in
        N — the block's push on the marker —, deepest penetration in m,
        contacts); empty unless reactions are tracked."""
        return self._native.reactions()

    @property
    def displacement(self) -> np.ndarray:
        """Every phyxel's displacement ``u − L0``, ``(D, H, W, 3)`` float32 (x, y, z), a new array."""
        return self._native.displacement()

    @property
    def rest(self) -> np.ndarray:
        """Every phyxel's plastic rest displacement ``L − L0``, ``(D, H, W, 3)``: the carved shape that stays."""
        return self._native.rest()

    @property
    def grid(self) -> Tuple[int, int, int]:
        """``(width, height, depth)`` in phyxels; arrays are ``(depth, height, width, 3)``."""
        return self._native.size

    @property
    def model(self) -> Model:
        return self._model

    def mesh(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The material's surface, where the density of the displaced phyxels
        is ½ (docs/model.md#the-material-and-its-surface): ``(vertices,
        faces, normals)``, vertices and normals ``(N, 3)`` float32 in world
        units, faces ``(M, 3)`` uint32 indices turned outwards."""
        return self._native.mesh()

    def render(
        self,
        view: str = "surface",
        size: Tuple[int, int] = (640, 480),
        channel: Optional[str] = None,
        range: Optional[float] = None,
        camera: Optional[Tuple[float, float, float]] = None,
        slice: Optional[Tuple[str, float]] = None,
    ) -> np.ndarray:
        """The volume drawn (docs/gpu.md#drawing-a-volume) as an RGBA
        ``(H, W, 4)`` uint8 array: ``view`` is ``"surface"`` (the carved
        material, clay-coloured unless ``channel`` colours it),
        ``"raymarch"`` (a channel as a cloud) or ``"slice"`` (``slice =
        ("y", 0.5)``: the axis and where it cuts, 0 to 1). ``channel`` is
        ``"magnitude"``, ``"x"``, ``"y"``, ``"z"`` or ``"density"``; ``camera``
        is (yaw, pitch, distance in half-diagonals)."""
        return self._native.render(view, tuple(size), channel, range, camera, slice)

    def __repr__(self) -> str:
        w, h, d = self.grid
        return f"Volume({self.model.name!r}, {w}×{h}×{d} phyxels, {self.backend}, step {self.steps})"


def _coat_only(name: str, is_property: bool):
    def refuse(self: Any, *args: Any, **kwargs: Any) -> Any:
        raise TypeError(f"{name}: a volume has no such thing yet (it has displacement, rest and reactions)")

    return property(refuse) if is_property else refuse


for _name in ("heights", "rest_lengths", "deformation", "velocity", "markers", "auto_range"):
    setattr(Volume, _name, _coat_only(_name, True))
for _name in ("add_output", "remove_output", "outputs", "set", "get", "set_heights", "listen", "stop_listening"):
    setattr(Volume, _name, _coat_only(_name, False))

def render(
    model: Model,
    out: str,
    seconds: float = 5.0,
    fps: float = 30.0,
    size: Tuple[int, int] = (640, 480),
    mode: Optional[str] = None,
    colormap: Optional[str] = None,
    source: Union[str, Sequence[str], None] = "own",
    backend: str = "auto",
    progress: bool = False,
) -> str:
    """Simulate ``model`` for ``seconds`` and write it as a video: ``.mp4``
    (through ffmpeg), ``.gif``, ``.png`` (the last frame) or a folder ``DIR/``
    of PNGs — what ``phyxel render`` does. ``source`` is ``"own"`` (the
    preset's scene or paths), a ``(kind, name)`` pair as
    :meth:`Simulation.add_source` takes, or None. Returns ``out``."""
    # "own": the Simulation starts with the model's own markers, as every front end does
    sim = Simulation(model, backend=backend, own_source=source is not None)
    if source is not None and source != "own":
        kind, name = (source, None) if isinstance(source, str) else source
        sim.add_source(kind, name)
    frames = max(1, round(seconds * fps))
    dt = model.time_step
    bar = _progress_bar(frames) if progress else None
    with Video(out, tuple(size), fps) as v:
        for k in range(frames):
            target = round(k / fps / dt)
            if target > sim.steps:
                sim.step(target - sim.steps)
            v.push(sim.render(mode, size, colormap))
            if bar is not None:
                bar(k + 1, frames)
    if bar is not None:
        bar.close()
    return out


def _png(rgba: np.ndarray) -> bytes:
    """An RGBA uint8 (H, W, 4) array as PNG bytes (zlib and the PNG chunks; no imaging library needed)."""
    h, w = rgba.shape[:2]
    raw = b"".join(b"\0" + rgba[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return _struct.pack(">I", len(data)) + kind + data + _struct.pack(">I", _zlib.crc32(kind + data) & 0xFFFFFFFF)

    head = _struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", _zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def _with_progress(n: int, progress: Any, call: Callable[[Any], Any]) -> Any:
    """``call(callback)`` with the callback ``progress`` asks for: its own,
    a bar (``True``, closed after), or none."""
    cb = _progress_bar(n) if progress is True else (progress or None)
    try:
        return call(cb)
    finally:
        if progress is True and cb is not None:
            cb.close()


class _progress_bar:
    """``progress=True``: tqdm's bar where tqdm is installed (its auto mode
    draws a widget in a notebook), else a one-line bar on a terminal, else
    (a notebook, a log) a line of plain text now and then."""

    def __init__(self, total: int):
        self.total = max(1, total)
        self.done = 0
        self.tty = _sys.stderr.isatty()
        self.bar = None
        self.said = -1
        try:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=self.total, unit="step")
        except ImportError:
            pass

    def __call__(self, done: int, total: int) -> None:
        if self.bar is not None:
            self.bar.update(done - self.done)
        elif self.tty:
            k = int(30 * done / max(1, total))
            _sys.stderr.write(f"\r[{'#' * k}{'.' * (30 - k)}] {done}/{total} steps")
            _sys.stderr.flush()
        else:
            tenth = 10 * done // max(1, total)
            if tenth != self.said:
                self.said = tenth
                print(f"{done}/{total} steps", file=_sys.stderr, flush=True)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.tty:
            _sys.stderr.write("\n")
