# Signatures of the compiled kernels (gvgraster/coverage/_assign.pyx), for type checkers.
import numpy as np

class Matching:
    n: int
    def __init__(self, n: int) -> None: ...
    def solve(self, cost: np.ndarray) -> np.ndarray: ...
