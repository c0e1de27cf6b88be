# Signatures of the compiled kernels (gvgraster/coverage/_frenet.pyx), for type checkers.
import numpy as np

def frenet_project(breaks: np.ndarray, coef: np.ndarray, closed: bool, curved: bool, length: float,
                   s_samples: np.ndarray, u_samples: np.ndarray, q: np.ndarray, start: np.ndarray, hint: np.ndarray,
                   off: np.ndarray, lo: np.ndarray, hi: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]: ...
