# Signatures of the compiled kernels (gvgraster/io/_rows.pyx), for type checkers.
import numpy as np

def csv_rows(columns: list[np.ndarray], kinds: str, words: list[str]) -> bytes: ...
