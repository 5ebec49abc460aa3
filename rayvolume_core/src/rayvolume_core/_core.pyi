from typing import Any, Optional, Sequence

def _build(
    extinction: Any, emission: Any, color_out: Any, transmittance_out: Any, view: Sequence[float], ortho: bool,
    index_to_world: Sequence[float], interpolation: int, subgrid: int, correct: bool, threads: int,
    clip_start: float, clip_end: float, exact: bool, points: Optional[Any] = ...,
) -> None: ...
def _pack_atlas(
    color: Any, transmittance: Optional[Any], out: Any, cols: int, alpha: float,
) -> None: ...
def cpu_count() -> int: ...
