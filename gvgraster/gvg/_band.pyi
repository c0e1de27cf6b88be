# Signatures of the compiled kernels (gvgraster/gvg/_band.pyx), for type checkers.
import numpy as np

def ridge_band(free: np.ndarray, feature: np.ndarray, sqdist: np.ndarray, contour: np.ndarray, arc: np.ndarray,
               lengths: np.ndarray, ratio: float) -> np.ndarray: ...
