from typing import Literal, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

INTERPOLATIONS: Tuple[str, str]
SUBGRIDS: Tuple[int, int, str]
DEFAULT_TOLERANCE: float
__version__: str

class BuildStats(TypedDict, total=False):
    """What a build did (build(stats=...), last_build_stats()).  Every build: ``subgrid`` (1, 3 or
    "adaptive") and ``refined_fraction`` (the fraction of voxels on shells run on the sub-grid's
    lattice: 0.0 for 1, 1.0 for 3).  Adaptive builds also: ``refined_voxels`` and ``voxels``
    (summed over the channels of RGB extinction), ``refined_shells`` and ``shells`` (the wavefront's
    shells that meet the grid: perspective, voxels at one L1 distance from the eye's nearest
    voxel; orthographic, slices)."""
    subgrid: Union[int, str]
    refined_fraction: float
    refined_voxels: int
    voxels: int
    refined_shells: int
    shells: int

def cpu_count() -> int: ...
def last_build_stats() -> Optional[BuildStats]: ...
def build(
    extinction: npt.NDArray[np.float32],
    emission: npt.NDArray[np.float32],
    *,
    eye: Optional[Sequence[float]] = ...,
    direction: Optional[Sequence[float]] = ...,
    index_to_world: Optional[npt.ArrayLike] = ...,
    interpolation: str = ...,
    subgrid: Union[Literal[1, 3], Literal["adaptive"]] = ...,
    threads: int = ...,
    correction: bool = ...,
    clip_start: float = ...,
    clip_end: float = ...,
    tolerance: float = ...,
    stats: Optional[dict] = ...,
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
