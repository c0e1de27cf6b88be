"""Hash every file `gvgraster cover` writes, on the bundled and the public maps.

    python tools/hash_outputs.py OUT.json [--maps DIR] [--jobs 2]
    python tools/hash_outputs.py --diff BEFORE.json AFTER.json

A refactor that must not change behaviour is checked by running this on the
code before and after it and diffing the two files: every output file is
hashed by SHA-256, run.json with its "seconds" block (wall times) removed.
Runs `python -m gvgraster cover` in subprocesses from the root of the
checkout the script is in (so that it imports that checkout's code), the
bundled maps named relative to it and the public ones as --maps gives them:
run.json records the map's path as given, so give both runs the same --maps.
--diff prints every file that differs or is missing and exits 1 if there is
any.
"""

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from realmaps import DEFAULT_MAPS, find_maps, safe_name  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def bundled():
    """(name, cover arguments) of the bundled maps; the paper's scenario with its config."""
    runs = [(p.stem, [f"maps/{p.name}"]) for p in sorted((ROOT / "maps").glob("*.png"))]
    runs.append(("paper_config", ["maps/paper_four_holes.png", "--config", "maps/paper_four_holes.toml"]))
    return runs


def digest(path):
    data = path.read_bytes()
    if path.name == "run.json":
        run = json.loads(data)
        run.pop("seconds", None)
        data = json.dumps(run, sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def run_one(name, args, tmp):
    out = Path(tmp) / name
    cmd = [sys.executable, "-m", "gvgraster", "cover", *args, "--out", str(out), "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=ROOT)
    files = {p.relative_to(out).as_posix(): digest(p) for p in sorted(out.rglob("*")) if p.is_file()}
    print(f"{name}: exit {proc.returncode}, {len(files)} files", file=sys.stderr, flush=True)
    return name, {"exit": proc.returncode, "stderr": proc.stderr, "files": files}


def hash_all(out_json, maps_dir, jobs):
    runs = bundled()
    if maps_dir.is_dir():
        runs += [(safe_name(p.relative_to(maps_dir)), [str(p), *extra]) for p, extra in find_maps(maps_dir)]
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(jobs) as pool:
        result = dict(pool.map(lambda r: run_one(*r, tmp), runs))
    Path(out_json).write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")


def diff(before_json, after_json):
    before = json.loads(Path(before_json).read_text())
    after = json.loads(Path(after_json).read_text())
    bad = 0
    for name in sorted(set(before) | set(after)):
        a, b = before.get(name), after.get(name)
        if a is None or b is None:
            print(f"{name}: only in {'after' if a is None else 'before'}")
            bad += 1
            continue
        if a["exit"] != b["exit"]:
            print(f"{name}: exit {a['exit']} -> {b['exit']}")
            bad += 1
        for f in sorted(set(a["files"]) | set(b["files"])):
            if a["files"].get(f) != b["files"].get(f):
                print(f"{name}/{f}: differs")
                bad += 1
    n = sum(len(r["files"]) for r in after.values())
    print(f"{len(after)} runs, {n} files, {bad} differences")
    return 1 if bad else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("out", nargs="?", help="where to write the hashes (JSON)")
    ap.add_argument("--diff", nargs=2, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--maps", type=Path, default=DEFAULT_MAPS)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    if args.diff:
        sys.exit(diff(*args.diff))
    if not args.out:
        ap.error("give OUT.json, or --diff BEFORE AFTER")
    hash_all(args.out, args.maps, args.jobs)


if __name__ == "__main__":
    main()
