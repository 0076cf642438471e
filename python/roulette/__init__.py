"""roulette from Python: render Mitsuba scenes to numpy arrays, compare termination rules.

    import roulette
    img = roulette.render("builtin:cornell-box", spp=64, seed=1, termination="rr:albedo",
                          defines={"res": "128"})          # float32 array, shape (H, W, 3)
    scene = roulette.load("scene.xml", defines={"method": "path"})   # parse and build once
    img, stats = scene.render(spp=16, termination="rr:mitsuba", stats=True)
    result = roulette.study("builtin:white-room", strategies=["rr:albedo", "rr:mitsuba"],
                            time=2, runs=4, out="study-dir")   # metrics.json as a dict
    roulette.diff(img, reference)                             # the `roulette diff` metrics

A render here is the command line's render: the same options give the same pixels, bit for
bit, as the EXR `roulette render` writes. Rendering releases the GIL; Ctrl-C stops it within
a pixel and raises KeyboardInterrupt (or, with ``on_interrupt="return"``, returns the samples
so far). Bad input raises :class:`RouletteError` with the command line's
``file:line:column: message``.
"""

from __future__ import annotations

import json
import sys
from os import PathLike
from typing import Any, Callable, Dict, Iterable, Mapping, Optional, Tuple, Union

import numpy as np

from . import _roulette
from ._roulette import RouletteError

__all__ = ["RouletteError", "Scene", "load", "render", "study", "diff", "read_exr", "rgb", "AOVS", "__version__"]
__version__: str = _roulette.__version__

#: The output variables ``aovs=`` accepts: first-hit ``albedo``, ``normal``, ``depth``,
#: ``position``; ``sample_count``; ``splitting`` (learned terminations).
AOVS: Tuple[str, ...] = tuple(_roulette.aov_names())

Progress = Union[bool, Callable[[int, int], Any], None]
Image = np.ndarray


def _array(buf: bytearray, height: int, width: int, channels: int) -> np.ndarray:
    a = np.frombuffer(buf, dtype="<f4")
    return a.reshape((height, width, channels) if channels > 1 else (height, width))


def _progress_callback(progress: Progress) -> Tuple[Optional[Callable[[int, int], Any]], Callable[[], None]]:
    """A callback for the native layer and a function that closes what it opened."""
    if progress is None or progress is False:
        return None, lambda: None
    if callable(progress):
        return progress, lambda: None
    try:
        from tqdm import tqdm  # type: ignore
    except ImportError:
        tqdm = None
    if tqdm is not None:
        bar = tqdm(total=0, unit="sample", unit_scale=True, file=sys.stderr)

        def update(done: int, total: int) -> None:
            if total and bar.total != total:
                bar.total = total
            bar.n = done
            bar.refresh()

        return update, bar.close
    last = [-1]

    def line(done: int, total: int) -> None:
        pct = int(100 * done / total) if total else -1
        if pct != last[0] and (pct % 10 == 0 or pct < 0):
            last[0] = pct
            print(f"roulette: {pct}%" if pct >= 0 else f"roulette: {done} samples", file=sys.stderr)

    return line, lambda: None


class Scene:
    """A scene parsed and built once (:func:`load`), rendered as often as wanted."""

    def __init__(self, native: Any) -> None:
        self._native = native

    @property
    def source(self) -> str:
        """The file or ``builtin:NAME`` the scene was loaded from."""
        return self._native.source

    @property
    def width(self) -> int:
        """The film's width in pixels."""
        return self._native.width

    @property
    def height(self) -> int:
        """The film's height in pixels."""
        return self._native.height

    @property
    def spp(self) -> int:
        """The sampler's ``sample_count`` in the file (the default of ``spp=``)."""
        return self._native.spp

    @property
    def seed(self) -> int:
        """The sampler's seed in the file (the default of ``seed=``)."""
        return self._native.seed

    @property
    def termination(self) -> str:
        """The termination rule the file's integrator names (default ``rr:mitsuba``)."""
        return self._native.termination

    @property
    def warnings(self) -> list:
        """What the loader warned about (properties nobody read, mapped 0.x names)."""
        return list(self._native.warnings)

    @property
    def load_seconds(self) -> float:
        """Seconds spent parsing the file, reading meshes and images and building the BVH."""
        return self._native.load_seconds

    @property
    def accel(self) -> str:
        """The ray-tracing backend that traces this scene: ``"bvh"``, ``"embree"`` or ``"embree-fast"``."""
        return self._native.accel

    def __repr__(self) -> str:
        return f"roulette.Scene({self.source!r}, {self.width}×{self.height})"

    def render(
        self,
        spp: Optional[int] = None,
        seed: Optional[int] = None,
        termination: Optional[str] = None,
        *,
        dielectric: Optional[str] = None,
        sampling: Optional[str] = None,
        sampler: Optional[str] = None,
        max_depth: Optional[int] = None,
        rr_depth: Optional[int] = None,
        time: Optional[float] = None,
        threads: Optional[int] = None,
        aovs: Union[str, Iterable[str], None] = None,
        stats: bool = False,
        progress: Progress = None,
        on_interrupt: str = "raise",
    ) -> Any:
        """Renders the scene; returns the image, a float32 array of shape (H, W, 3), linear RGB.

        The options are the command line's (``roulette render --help``); None keeps the
        scene file's value. ``termination`` is any rule (``"rr:albedo"``, ``"cutoff:5"``,
        ``"split:4+rr:mitsuba"``) or learned strategy (``"ears"``, ``"adrrs:rr"``; then
        ``time=`` seconds may replace ``spp``). ``threads`` changes the speed, never the image.
        ``sampler``: ``"independent"`` (as Mitsuba) or ``"sobol"`` (Owen-scrambled Sobol:
        less noise at equal samples, the same expectation); None keeps the scene's.

        With ``aovs`` (a list or a comma-separated string of :data:`AOVS`), the result is
        ``(image, channels)`` with ``channels`` a dict of arrays named as in the EXR
        (``"albedo"`` (H, W, 3), ``"N"``, ``"P"``, ``"depth"`` (H, W), ``"sample_count"``,
        ``"splitting"``). With ``stats=True`` the statistics (the ``--stats`` JSON as a dict)
        come last: ``(image, stats)`` or ``(image, channels, stats)``.

        ``progress``: True for a tqdm bar (a line per 10% without tqdm), or a callable
        ``f(done, total)`` called from the calling thread about every 50 ms (total is 0 for a
        time budget). ``on_interrupt``: ``"raise"`` re-raises KeyboardInterrupt after the
        render stopped; ``"return"`` returns the samples so far (``stats["interrupted"]``).
        """
        if isinstance(aovs, str):
            aov_list = [a.strip() for a in aovs.split(",") if a.strip()]
        else:
            aov_list = list(aovs) if aovs is not None else []
        callback, close = _progress_callback(progress)
        try:
            buf, chans, stats_json, _interrupted = self._native.render(
                spp=spp,
                seed=seed,
                termination=termination,
                dielectric=dielectric,
                sampling=sampling,
                sampler=sampler,
                max_depth=max_depth,
                rr_depth=rr_depth,
                time=time,
                threads=threads,
                aovs=aov_list,
                progress=callback,
                on_interrupt=on_interrupt,
            )
        finally:
            close()
        h, w = self.height, self.width
        image = _array(buf, h, w, 3)
        result: list = [image]
        if aov_list:
            result.append(_group(chans, h, w))
        if stats:
            result.append(json.loads(stats_json))
        return result[0] if len(result) == 1 else tuple(result)


def _group(chans: Mapping[str, bytearray], h: int, w: int) -> Dict[str, np.ndarray]:
    """EXR channels (``albedo.R``, …) grouped into arrays by the name before the dot."""
    groups: Dict[str, list] = {}
    for name, buf in chans.items():
        base = name.split(".")[0]
        groups.setdefault(base, []).append(_array(buf, h, w, 1))
    return {k: (np.stack(v, axis=-1) if len(v) > 1 else v[0]) for k, v in groups.items()}


def load(source: Union[str, PathLike], defines: Optional[Mapping[str, Any]] = None, *,
         rect_solid_angle: bool = False, accel: Optional[str] = None) -> Scene:
    """Parses and builds a scene: a Mitsuba 3 (or 0.x) XML file or ``builtin:NAME``
    (``cornell-box``, ``white-room``, ``dark-room``, ``glass``, ``furnace``, …).

    ``defines`` sets ``<default>`` parameters as the command line's ``-D NAME=VALUE`` (values
    are converted with ``str``); one the scene never refers to (no ``$NAME``) is an error, as
    in Mitsuba 3. ``rect_solid_angle`` samples rectangle lights by solid angle.
    ``accel`` picks the ray-tracing backend, ``"auto"``, ``"bvh"``, ``"embree"`` or ``"embree-fast"``
    (default: ``ROULETTE_ACCEL``, else ``"auto"``: the BVH below 1024 triangles, Embree from
    there where the build found it), as the command line's ``--accel``.
    Raises :class:`RouletteError` for a bad file, naming its file, line and column.
    """
    d = {str(k): str(v) for k, v in (defines or {}).items()}
    return Scene(_roulette.load(str(source), d, rect_solid_angle, accel))


def render(source: Union[str, PathLike], spp: Optional[int] = None, seed: Optional[int] = None,
           termination: Optional[str] = None, *, defines: Optional[Mapping[str, Any]] = None,
           **options: Any) -> Any:
    """Loads ``source`` and renders it once: ``load(source, defines).render(spp, seed,
    termination, **options)`` (see :meth:`Scene.render` for the options and the result)."""
    rect = bool(options.pop("rect_solid_angle", False))
    accel = options.pop("accel", None)
    return load(source, defines, rect_solid_angle=rect, accel=accel).render(spp, seed, termination, **options)


def study(source: Union[str, PathLike], strategies: Union[str, Iterable[str]], *,
          spp: Optional[int] = None, time: Optional[float] = None, runs: int = 4,
          out: Union[str, PathLike, None] = None, seed: int = 1,
          defines: Optional[Mapping[str, Any]] = None, reference: Union[str, PathLike, None] = None,
          reference_spp: int = 1024, reference_termination: str = "rr:mitsuba",
          cache_dir: Union[str, PathLike, None] = None, max_depth: Optional[int] = None,
          rr_depth: Optional[int] = None, dielectric: Optional[str] = None,
          sampler: Optional[str] = None,
          threads: Optional[int] = None, verbose: bool = False,
          on_interrupt: str = "raise") -> Dict[str, Any]:
    """Compares termination strategies as ``roulette study`` does and writes its outputs
    (``index.html``, ``metrics.json``, ``metrics.csv``, images) to ``out`` (default
    ``study-<scene>``); returns the content of ``metrics.json`` as a dict (per strategy: spp,
    seconds, relMSE, bias², variance, efficiency, curves).

    ``strategies``: a list of specs (or one string separated by ``;``), each a termination
    optionally followed by ``/DIELECTRIC`` and/or ``/SAMPLER`` (``rr:albedo/sobol``);
    ``sampler`` is the sampler of those that name none, and of the reference. Give ``spp`` (equal samples) or ``time`` (equal
    seconds per run). Without ``reference`` the reference is rendered with
    ``reference_spp`` samples (cached in ``cache_dir`` when given). An interrupted study
    writes the strategies it finished; ``on_interrupt="return"`` then returns them
    (``"interrupted": true``) instead of raising KeyboardInterrupt.
    """
    spec = strategies if isinstance(strategies, str) else ";".join(strategies)
    d = {str(k): str(v) for k, v in (defines or {}).items()}
    path, _interrupted = _roulette.study(
        str(source), spec, defines=d, spp=spp, time=time, runs=runs,
        out=None if out is None else str(out), seed=seed,
        reference=None if reference is None else str(reference), reference_spp=reference_spp,
        reference_termination=reference_termination,
        cache_dir=None if cache_dir is None else str(cache_dir), max_depth=max_depth,
        rr_depth=rr_depth, dielectric=dielectric, sampler=sampler, threads=threads, verbose=verbose,
        on_interrupt=on_interrupt)
    with open(path) as f:
        return json.load(f)


def _rgb(a: Any, name: str) -> bytes:
    arr = np.ascontiguousarray(np.asarray(a, dtype="<f4"))
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise RouletteError(f"diff: {name} must have shape (H, W, 3), not {arr.shape}")
    return arr.tobytes()


def diff(a: Any, b: Any) -> Dict[str, Any]:
    """The ``roulette diff`` metrics of image ``a`` against reference ``b`` (arrays of shape
    (H, W, 3)): per channel ``mse``, ``rel_mse``, ``mae``, ``max_abs_error``, ``mean_a``,
    ``mean_b`` (lists of 3 floats), computed by the same code as the command line."""
    ba, bb = _rgb(a, "a"), _rgb(b, "b")
    if np.shape(a) != np.shape(b):
        raise RouletteError(f"diff: images must have the same size, not {np.shape(a)} and {np.shape(b)}")
    return json.loads(_roulette.diff(ba, bb))


def read_exr(path: Union[str, PathLike]) -> Dict[str, np.ndarray]:
    """Reads an EXR's channels as float32 arrays of shape (H, W), by name (``R``, ``G``,
    ``B``, ``albedo.R``, ``variance.R``, …); :func:`rgb` stacks R, G, B."""
    w, h, chans = _roulette.read_exr(str(path))
    return {name: _array(buf, h, w, 1) for name, buf in chans}


def rgb(channels: Mapping[str, np.ndarray], prefix: str = "") -> np.ndarray:
    """Stacks ``prefix + R/G/B`` of :func:`read_exr`'s result into an (H, W, 3) array."""
    return np.stack([channels[prefix + c] for c in "RGB"], axis=-1)
