"""Draw the bundled maps in maps/ (8-bit PNG: 255 free, 0 blocked).

Run from the repository root:  python tools/make_maps.py

The maps are small hand-designed scenes in general position (no four
obstacles equidistant to one point), so that their GVGs have the textbook
counts E = 3M - 3 and V = 2M - 2 for M >= 2 holes.
"""

from pathlib import Path

import cv2
import numpy as np

MAPS = Path(__file__).resolve().parents[1] / "maps"


def _canvas(width, height):
    return np.full((height, width), 255, np.uint8)


def _rect(img, c0, r0, c1, r1):
    img[r0:r1 + 1, c0:c1 + 1] = 0


def _poly(img, points):
    cv2.fillPoly(img, [np.array(points, np.int32)], 0)


def paper_four_holes():
    """A reconstruction of the paper's scenario: a 372 x 247 rectangle with
    four holes (nine GVG cells). The paper's image is not available; the
    holes' shapes and places are ours."""
    img = _canvas(372, 247)
    _rect(img, 50, 40, 120, 90)
    cv2.circle(img, (252, 72), 35, 0, -1)
    _poly(img, [(88, 152), (172, 141), (139, 211)])
    _poly(img, [(231, 150), (321, 166), (309, 206), (224, 189)])
    return img


def single_hole():
    """One rectangular hole: the GVG is one closed loop without a node."""
    img = _canvas(120, 80)
    _rect(img, 40, 25, 75, 50)
    return img


def corridor():
    """A corridor between two long walls: three edges, two nodes."""
    img = _canvas(200, 60)
    _rect(img, 20, 15, 180, 22)
    _rect(img, 26, 37, 173, 44)
    return img


def t_junction():
    """A T-shaped corridor between three blocks: six edges, four nodes."""
    img = _canvas(160, 120)
    _rect(img, 15, 20, 146, 44)
    _rect(img, 14, 63, 68, 108)
    _rect(img, 87, 61, 147, 106)
    return img


def rooms_doors():
    """Four rooms with doors: walls from the outer wall (part of C0), a
    free-standing central cross, and a table in two of the rooms."""
    img = _canvas(200, 160)
    img[:4, :] = img[-4:, :] = 0
    img[:, :4] = img[:, -4:] = 0
    _rect(img, 95, 0, 101, 29)      # vertical wall, upper stub
    _rect(img, 95, 46, 101, 114)    # central cross, vertical arm
    _rect(img, 95, 129, 101, 159)   # vertical wall, lower stub
    _rect(img, 0, 75, 34, 81)       # horizontal wall, left stub
    _rect(img, 51, 75, 139, 81)     # central cross, horizontal arm
    _rect(img, 157, 75, 199, 81)    # horizontal wall, right stub
    _rect(img, 30, 30, 55, 48)      # table, upper-left room
    cv2.circle(img, (150, 118), 12, 0, -1)  # round table, lower-right room
    return img


ALL = {
    "paper_four_holes": paper_four_holes,
    "single_hole": single_hole,
    "corridor": corridor,
    "t_junction": t_junction,
    "rooms_doors": rooms_doors,
}


def main():
    MAPS.mkdir(exist_ok=True)
    for name, draw in ALL.items():
        path = MAPS / f"{name}.png"
        cv2.imwrite(str(path), draw())
        print(path.relative_to(MAPS.parent))


if __name__ == "__main__":
    main()
