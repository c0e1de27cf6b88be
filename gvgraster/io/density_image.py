"""A density read from a grey image of the map's size (the setting
``density_image``)."""

import os

import numpy as np

from gvgraster.exceptions import DensityError

__all__ = ["density_from_image"]


# Full scale of each grey Pillow mode: grey value / full scale, so white = 1.
_IMAGE_SCALES = {"1": 1, "L": 255, "I;16": 65535, "I;16L": 65535, "I;16B": 65535, "I;16N": 65535}


def density_from_image(path: str | os.PathLike, shape: tuple[int, int]) -> np.ndarray:
    """Read a density from a grey image of the map's size.

    Parameters
    ----------
    path : str or os.PathLike
        A grey image file (8 or 16 bit; for example PNG or PGM).  Pixel
        (row, col) of the image is the density of map pixel (row, col), so
        row 0 is the top of the map, as in the map image itself.
    shape : tuple of int
        The map's (H, W).

    Returns
    -------
    phi : (H, W) ndarray of float64
        Grey value divided by the full scale of the image's bit depth:
        255 for 8-bit images, 65535 for 16-bit ones (Pillow reads 16-bit PGM
        files of any maxval on the 0..65535 scale), 1 for bilevel ones.  So
        white is 1 and black is 0.

    Raises
    ------
    DensityError
        If the file cannot be read, is not a grey image, or is not of size
        `shape` (the message names both sizes).
    """
    from PIL import Image, UnidentifiedImageError

    shape = tuple(int(n) for n in shape)
    if len(shape) != 2 or min(shape) <= 0:
        raise ValueError(f"shape must be (H, W) with positive sizes, got {shape}")
    name = os.fspath(path)
    try:
        with Image.open(name) as image:
            width, height = image.size
            if (height, width) != shape:
                raise DensityError(
                    f"density image {name!r} is {width} x {height} pixels (W x H) "
                    f"but the map is {shape[1]} x {shape[0]}"
                )
            mode = image.mode
            if mode not in _IMAGE_SCALES and mode != "I":
                raise DensityError(
                    f"density image {name!r} must be a grey image (8 or 16 bit), "
                    f"got Pillow mode {mode!r}; convert it to greyscale"
                )
            values = np.asarray(image)
    except DensityError:
        raise
    except (OSError, UnidentifiedImageError, Image.DecompressionBombError, ValueError,
            SyntaxError) as exc:
        raise DensityError(f"cannot read density image {name!r}: {exc}") from None
    if mode == "I":
        # 16-bit data that Pillow widened to int32 (e.g. PGM with maxval > 255).
        if values.size and (values.min() < 0 or values.max() > 65535):
            raise DensityError(
                f"density image {name!r} has values outside 0..65535 "
                f"({values.min()}..{values.max()}); use an 8- or 16-bit grey image"
            )
        scale = 65535
    else:
        scale = _IMAGE_SCALES[mode]
    return values.astype(np.float64) / scale
