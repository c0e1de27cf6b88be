# Signatures of the compiled kernels (gvgraster/coverage/_control.pyx), for type checkers.
from collections.abc import Sequence

import numpy as np

CUMS: tuple[str, ...]

class Cells:
    def __init__(self, cells: Sequence[tuple], bounds: np.ndarray, rewritten: bool, normal: Sequence[float],
                 tangent: Sequence[float], min_stretch: float, slab: float) -> None: ...
    def regions(self, s: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def candidates(self, s: np.ndarray, delta: np.ndarray, speed_cubed: np.ndarray, gain: float, dt: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
    def step(self, s: np.ndarray, delta: np.ndarray, speed_cubed: np.ndarray, gain: float, dt: float,
             labels: np.ndarray, label: np.ndarray, allowed: np.ndarray | None,
             frame: tuple[float, float, float, float, float]) -> tuple[np.ndarray, np.ndarray]: ...
