# Signatures of the compiled kernels (gvgraster/gvg/_cells.pyx), for type checkers.
import numpy as np

def label_moments(labels: np.ndarray, k: int) -> np.ndarray: ...
