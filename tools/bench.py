"""Benchmark `gvgraster gvg` against its unavoidable primitive, in one run.

    python tools/bench.py            # 4096 x 4096, about 400 obstacles
    python tools/bench.py --size 1024 --obstacles 25

Prints, on the same map and in the same process (medians of interleaved
repetitions: this machine's timings vary by a factor of 1.5 from run to run):
* one scipy.ndimage.distance_transform_edt(..., return_indices=True);
* the naive chain: that EDT + skimage skeletonize of the whole free space +
  skimage watershed of -clearance seeded by the skeleton;
* `gvgraster gvg --no-figures` (reading the PNG and writing every file);
and the ratios gvg / EDT (target <= 2) and naive / gvg (target >= 4), then
the peak memory of `gvgraster gvg --no-figures` in a fresh process
(target <= 1.5 GB).
"""

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage as ndi

ROOT = Path(__file__).resolve().parents[1]


def bench_map(size, obstacles, seed=0):
    """A square map with random discs and boxes (white free, black blocked)."""
    rng = np.random.default_rng(seed)
    img = np.full((size, size), 255, np.uint8)
    scale = size / 4096
    for _ in range(obstacles):
        r, c = rng.integers(0, size, 2)
        radius = int(rng.integers(10, 60) * scale) + 2
        if rng.random() < 0.5:
            cv2.circle(img, (int(c), int(r)), radius, 0, -1)
        else:
            cv2.rectangle(img, (int(c) - radius, int(r) - radius // 2),
                          (int(c) + radius, int(r) + radius // 2), 0, -1)
    return img


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=4096)
    parser.add_argument("--obstacles", type=int, default=400)
    parser.add_argument("--skip-naive", action="store_true", help="skip the slow naive chain")
    parser.add_argument("--repeat", type=int, default=5, help="timed repetitions (default 5)")
    args = parser.parse_args(argv)

    sys.path.insert(0, str(ROOT))
    from skimage.morphology import skeletonize
    from skimage.segmentation import watershed

    from gvgraster.cli import main as gvgraster

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = tmp / "bench.png"
        cv2.imwrite(str(path), bench_map(args.size, args.obstacles))
        free = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127
        print(f"map: {args.size} x {args.size}, {args.obstacles} obstacles drawn, "
              f"{free.mean():.0%} free")

        gvgraster(["gvg", str(path), "--out", str(tmp / "warm"), "--no-figures", "--quiet"])
        edt, gvg = [], []
        for k in range(args.repeat):  # interleaved, so that both see the same machine
            edt.append(timed(lambda: ndi.distance_transform_edt(free, return_indices=True))[0])
            t, code = timed(lambda: gvgraster(["gvg", str(path), "--out", str(tmp / f"out{k}"),
                                               "--no-figures", "--quiet"]))
            assert code == 0
            gvg.append(t)
        t_edt, t_gvg = np.median(edt), np.median(gvg)
        print(f"EDT with indices           {t_edt:6.2f} s   (median of {args.repeat}: "
              f"{', '.join(f'{t:.2f}' for t in edt)})")
        print(f"gvgraster gvg --no-figures {t_gvg:6.2f} s   (median of {args.repeat}: "
              f"{', '.join(f'{t:.2f}' for t in gvg)})")
        print(f"ratio gvg / EDT   = {t_gvg / t_edt:5.2f}  (target <= 2)")
        if not args.skip_naive:
            def naive():
                dist = ndi.distance_transform_edt(free, return_indices=True)[0]
                skeleton = skeletonize(free)
                markers = ndi.label(skeleton, structure=np.ones((3, 3)))[0]
                return watershed(-dist, markers=markers, mask=free)

            t_naive, _ = timed(naive)
            print(f"naive EDT + skeletonize + watershed {t_naive:6.2f} s")
            print(f"ratio naive / gvg = {t_naive / t_gvg:5.2f}  (target >= 4)")

        subprocess.run([sys.executable, "-m", "gvgraster", "gvg", str(path), "--out",
                        str(tmp / "mem"), "--no-figures", "--quiet"], check=True, stdout=subprocess.DEVNULL)
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(f"peak memory of gvgraster gvg --no-figures (fresh process): {peak:.0f} MB  (target <= 1500)")


if __name__ == "__main__":
    main()
