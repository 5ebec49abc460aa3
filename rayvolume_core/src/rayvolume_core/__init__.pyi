from typing import Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

INTERPOLATIONS: Tuple[str, str]
SUBGRIDS: Tuple[int, int]
__version__: str

def cpu_count() -> int: ...
def build(
    extinction: npt.NDArray[np.float32],
    emission: npt.NDArray[np.float32],
    *,
    eye: Optional[Sequence[float]] = ...,
    direction: Optional[Sequence[float]] = ...,
    index_to_world: Optional[npt.ArrayLike] = ...,
    interpolation: str = ...,
    subgrid: int = ...,
    threads: int = ...,
    correction: bool = ...,
    clip_start: float = ...,
    clip_end: float = ...,
    origin: Optional[Sequence[float]] = ...,
) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
def build_exact(
    extinction: npt.NDArray[np.float32],
    emission: npt.NDArray[np.float32],
    *,
    eye: Optional[Sequence[float]] = ...,
    direction: Optional[Sequence[float]] = ...,
    index_to_world: Optional[npt.ArrayLike] = ...,
    threads: int = ...,
    clip_start: float = ...,
    clip_end: float = ...,
    points: Optional[npt.ArrayLike] = ...,
    origin: Optional[Sequence[float]] = ...,
) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
