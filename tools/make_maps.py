"""Draw the bundled maps in maps/ (8-bit PNG: 255 free, 0 blocked).

Run from the repository root:  python tools/make_maps.py
A large floor plan, not bundled:  python tools/make_maps.py --floor-plan OUT.png [--size 4096]

The bundled maps are small hand-designed scenes in general position (no four
obstacles equidistant to one point), so that their GVGs have the textbook
counts E = 3M - 3 and V = 2M - 2 for M >= 2 holes.
"""

import argparse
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


def floor_plan(size=4096):
    """A building of ``size`` x ``size`` pixels (not bundled; for
    benchmarks at scale): outer walls, a corridor across the middle with
    three doors on each side, three rooms above and below it whose walls
    stop short of the outer wall, two tables, a desk and a pillar. At 4096
    it has 15.7 million free pixels, 9 obstacles and 23 GVG cells."""
    def px(v):
        return round(v * size / 4096)

    w = max(2, px(24))
    img = _canvas(size, size)
    img[:w], img[-w:], img[:, :w], img[:, -w:] = 0, 0, 0, 0
    door = px(240)
    for y in (px(1850), px(2250)):  # the corridor's walls, three doors each
        img[y:y + w, :] = 0
        for x in (px(650), px(2000), px(3400)):
            img[y:y + w, x - door // 2:x + door // 2] = 255
    for x in (px(1300), px(2700)):  # the rooms' walls, a gap at the outer wall
        img[px(260):px(1850), x:x + w] = 0
        img[px(2250):size - px(260), x:x + w] = 0
    cv2.rectangle(img, (px(500), px(700)), (px(800), px(1100)), 0, -1)       # a table
    cv2.circle(img, (px(3300), px(3000)), px(180), 0, -1)                    # a round table
    cv2.rectangle(img, (px(1800), px(3000)), (px(2200), px(3250)), 0, -1)    # a desk
    cv2.circle(img, (px(2048), px(2050)), px(40), 0, -1)                     # a pillar in the corridor
    return img


ALL = {
    "paper_four_holes": paper_four_holes,
    "single_hole": single_hole,
    "corridor": corridor,
    "t_junction": t_junction,
    "rooms_doors": rooms_doors,
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floor-plan", type=Path, metavar="OUT", help="write floor_plan() to OUT instead")
    parser.add_argument("--size", type=int, default=4096, help="the floor plan's side in pixels (default 4096)")
    args = parser.parse_args(argv)
    if args.floor_plan:
        if args.floor_plan.exists():
            raise SystemExit(f"{args.floor_plan} exists; remove it or name another file")
        cv2.imwrite(str(args.floor_plan), floor_plan(args.size))
        print(args.floor_plan)
        return
    MAPS.mkdir(exist_ok=True)
    for name, draw in ALL.items():
        path = MAPS / f"{name}.png"
        cv2.imwrite(str(path), draw())
        print(path.relative_to(MAPS.parent))


if __name__ == "__main__":
    main()
