"""Type stubs of roulette's native module (python/src/lib.rs); the documented API is the
package's (roulette/__init__.py), which wraps these."""

from typing import Any, Callable, Dict, List, Optional, Tuple, final

__all__ = ["RouletteError", "__version__", "Scene", "load", "study", "diff", "read_exr", "aov_names"]
__version__: str

class RouletteError(ValueError):
    """Bad input, with the command line's ``file:line:column: message``."""

@final
class Scene:
    """A scene loaded and built once."""

    @property
    def source(self) -> str: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def spp(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def load_seconds(self) -> float: ...
    @property
    def accel(self) -> str: ...
    @property
    def termination(self) -> str: ...
    def render(
        self,
        *,
        spp: Optional[int] = None,
        seed: Optional[int] = None,
        termination: Optional[str] = None,
        dielectric: Optional[str] = None,
        sampling: Optional[str] = None,
        sampler: Optional[str] = None,
        max_depth: Optional[int] = None,
        rr_depth: Optional[int] = None,
        time: Optional[float] = None,
        threads: Optional[int] = None,
        aovs: Optional[List[str]] = None,
        progress: Optional[Callable[[int, int], Any]] = None,
        on_interrupt: str = "raise",
    ) -> Tuple[bytearray, Dict[str, bytearray], str, bool]:
        """Renders; returns (image float32 bytes, {channel: bytes}, stats JSON, interrupted)."""

def load(
    source: str, defines: Optional[Dict[str, str]] = None, rect_solid_angle: bool = False, accel: Optional[str] = None
) -> Scene:
    """Loads and builds a scene."""

def study(
    source: str,
    strategies: str,
    *,
    defines: Optional[Dict[str, str]] = None,
    spp: Optional[int] = None,
    time: Optional[float] = None,
    runs: int = 4,
    out: Optional[str] = None,
    seed: int = 1,
    reference: Optional[str] = None,
    reference_spp: int = 1024,
    reference_termination: Optional[str] = None,
    cache_dir: Optional[str] = None,
    max_depth: Optional[int] = None,
    rr_depth: Optional[int] = None,
    dielectric: Optional[str] = None,
    sampler: Optional[str] = None,
    threads: Optional[int] = None,
    verbose: bool = False,
    on_interrupt: str = "raise",
) -> Tuple[str, bool]:
    """Runs a study; returns (path of metrics.json, interrupted)."""

def diff(a: bytes, b: bytes) -> str:
    """The diff metrics of two float32 RGB images (bytes), as JSON."""

def read_exr(path: str) -> Tuple[int, int, List[Tuple[str, bytearray]]]:
    """Reads an EXR: (width, height, [(channel, float32 bytes)])."""

def aov_names() -> List[str]:
    """The names ``aovs=`` accepts."""
