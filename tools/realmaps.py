"""Run `gvgraster cover` on every public map and write docs/realmaps.md.

    python tools/realmaps.py [--maps DIR] [--out DOC] [--robots 20] [--jobs 1]

The maps (default ../shared/maps-public next to the repository) are test data
only: they are read in place and never copied into the repository.  Found
recursively: every *.yaml / *.yml (ROS map_server), every *.map (MovingAI) and
every *.png / *.pgm that no YAML in its folder names (plain images, resolution
1 unless listed in PLAIN_RESOLUTION).

For each map, `gvgraster cover MAP --out TMP/<name> --quiet` runs in a
subprocess with the default settings; its wall time is measured and run.json
is read from the output folder.  The GVG figure (fig_gvg.png) is shrunk to at
most 360 px wide into <DOC folder>/<DOC stem>/<name>.png.  A map whose run
fails gets a row with the exit code and the last line of stderr.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps-public"
DEFAULT_DOC = ROOT / "docs" / "realmaps.md"
THUMB_WIDTH = 360
IMAGE_EXTS = {".png", ".pgm"}
YAML_EXTS = {".yaml", ".yml"}
# Plain images whose metres per pixel are known (maps-public/README.md and the
# Stage launch files): without --resolution they would be read at 1 unit/px.
PLAIN_RESOLUTION = {
    "willow-full.pgm": 0.1,
    "willow-full-0.05.pgm": 0.05,
}


def yaml_images(yaml_path):
    """The resolved image path a map_server YAML names, or None if unreadable."""
    try:
        meta = yaml.safe_load(yaml_path.read_text())
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        return None
    if not isinstance(meta, dict) or not isinstance(meta.get("image"), str):
        return None
    image = Path(meta["image"])
    if not image.is_absolute():
        image = yaml_path.parent / image
    return image.resolve()


def find_maps(maps_dir):
    """(path, extra cover arguments) for every map under maps_dir, sorted by path."""
    files = sorted(p for p in maps_dir.rglob("*") if p.is_file())
    named = set()
    for p in files:
        if p.suffix.lower() in YAML_EXTS:
            image = yaml_images(p)
            if image is not None:
                named.add(image)
    maps = []
    for p in files:
        ext = p.suffix.lower()
        if ext in YAML_EXTS or ext == ".map":
            maps.append((p, []))
        elif ext in IMAGE_EXTS and p.resolve() not in named:
            extra = []
            if p.name in PLAIN_RESOLUTION:
                extra = ["--resolution", str(PLAIN_RESOLUTION[p.name])]
            maps.append((p, extra))
    return maps


def safe_name(rel):
    """A file name for a map's relative path: 'a/b.c' -> 'a__b_c'."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", rel.as_posix().replace("/", "__"))


def thumbnail(src, dst, width=THUMB_WIDTH):
    with Image.open(src) as img:
        img = img.convert("RGB")
        if img.width > width:
            height = max(1, round(img.height * width / img.width))
            img = img.resize((width, height), Image.LANCZOS)
        # a palette keeps the thumbnails small; the figures use few colours
        img = img.quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        img.save(dst, optimize=True)


def run_one(path, extra, rel, maps_dir, tmp, thumbs, robots, timeout):
    name = safe_name(rel)
    out = tmp / name
    cmd = [sys.executable, "-m", "gvgraster", "cover", str(path), "--out", str(out), "--quiet"]
    if robots != 20:
        cmd += ["--robots", str(robots)]
    cmd += extra
    row = {"map": rel.as_posix(), "name": name, "extra": extra}
    t = time.perf_counter()
    try:
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        row.update(seconds=time.perf_counter() - t, code=None,
                   error=f"timed out after {timeout:g} s")
        return row
    row["seconds"] = time.perf_counter() - t
    row["code"] = proc.returncode
    if proc.returncode != 0:
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        last = lines[-1].strip() if lines else "(no stderr)"
        # no machine-specific paths in the document
        row["error"] = last.replace(str(maps_dir), "maps-public").replace(str(tmp), "TMP")
        return row
    try:
        row["run"] = json.loads((out / "run.json").read_text())
    except (OSError, ValueError) as exc:
        row["error"] = f"exit 0 but run.json unreadable: {exc}"
        return row
    fig = out / "fig_gvg.png"
    if fig.exists():
        thumbnail(fig, thumbs / f"{name}.png")
        row["thumb"] = f"{thumbs.name}/{name}.png"
    return row


def fmt_res(value):
    return f"{value:g}"


def field(run, *keys):
    """run[k1][k2]..., or '-' when run.json has no such key."""
    value = run
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            return "-"
        value = value[key]
    return value


def removed_obstacles(run):
    removed = field(run, "removed", "obstacles")  # a list, or "-"
    return len(removed) if isinstance(removed, list) else removed


def table_row(row):
    run = row.get("run")
    if run is None:
        code = "timeout" if row["code"] is None else f"exit {row['code']}"
        msg = row["error"].replace("|", "\\|")
        return (f"| `{row['map']}` | | | {row['seconds']:.1f} | | | | | | | "
                f"{code}: {msg} |")
    j0, j1 = field(run, "J", "start"), field(run, "J", "final")
    ok = all(isinstance(j, (int, float)) for j in (j0, j1)) and j0 > 0
    drop = f"{100 * (1 - j1 / j0):.1f} %" if ok else "-"
    res = field(run, "map", "resolution")
    res = fmt_res(res) if isinstance(res, (int, float)) else res
    return (f"| `{row['map']}` | {field(run, 'map', 'width')} x {field(run, 'map', 'height')} | "
            f"{res} | {row['seconds']:.1f} | {field(run, 'obstacles')} | "
            f"{removed_obstacles(run)} | {field(run, 'cells_before_merge')} | "
            f"{field(run, 'cells')} | {field(run, 'robots')} | {drop} | ok |")


def write_doc(doc, rows, maps_dir, robots, jobs, date):
    cmd = "gvgraster cover MAP --out TMP/<name> --quiet"
    if robots != 20:
        cmd += f" --robots {robots}"
    special = ", ".join(f"`{k}` {v:g} m/px" for k, v in PLAIN_RESOLUTION.items())
    ok = sum(1 for r in rows if "run" in r)
    from gvgraster.settings import defaults

    d = defaults("cover")

    intro = (
        "Every map in `maps-public/` (the shared folder of public robotics and path-finding maps, "
        "read in place and not part of this repository: see its README for sources and licences) "
        "was run through"
    )
    settings = (
        f"with the default settings ({robots} robots, `--gvg auto`, `--unknown blocked`, "
        f"`--min-obstacle-area {d['min_obstacle_area']:g}`, `--spur-length {d['spur_length']:g}`, "
        f"`--robot-radius {d['robot_radius']:g}`, seed 0), one subprocess per map. "
        f"Plain images are read at 1 world unit per pixel except {special} (passed as "
        f"`--resolution`); MovingAI maps are at 1 unit per cell. "
        f"Run on {date} on a {os.cpu_count()}-core machine, {jobs} map(s) at a time; "
        f"seconds are the wall time of the whole `gvgraster cover` process "
        f"(Python start-up, reading, GVG, cells, balancing, coverage simulation and all figures). "
        f"{ok} of {len(rows)} maps ran."
    )
    columns = (
        "Columns: obstacles = obstacle components kept; removed = obstacles smaller than "
        "`--min-obstacle-area` dropped; cells = GVG cells before and after merging the cells "
        "whose share of the robots is below one; J drop = 1 - J_final / J_start of the geodesic "
        "coverage cost (README)."
    )
    header = (
        "| map | size (W x H) | resolution | seconds | obstacles | obstacles removed "
        "| GVG cells before merging | cells after merging | robots | J drop | status |"
    )
    lines = [
        "# gvgraster on public maps",
        "",
        "Generated by `python tools/realmaps.py`; do not edit by hand.",
        "",
        intro,
        "",
        "```",
        cmd,
        "```",
        "",
        settings,
        "",
        columns,
        "",
        header,
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [table_row(r) for r in rows]
    lines += ["", "## GVG figures", ""]
    for r in rows:
        lines.append(f"### `{r['map']}`")
        lines.append("")
        if "thumb" in r:
            lines.append(f"![GVG of {r['map']}]({r['thumb']})")
        elif "run" in r:
            lines.append("(no fig_gvg.png written)")
        else:
            lines.append(f"Not run: {r['error']}")
        lines.append("")
    doc.write_text("\n".join(lines))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=Path, default=DEFAULT_MAPS,
                        help=f"folder of public maps (default {DEFAULT_MAPS})")
    parser.add_argument("--out", type=Path, default=DEFAULT_DOC,
                        help="markdown file to write; thumbnails go to the folder next to it "
                             "named after its stem (default docs/realmaps.md, docs/realmaps/)")
    parser.add_argument("--robots", type=int, default=20, help="robots per map (default 20)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="maps run at once (default 1; more distorts the timings)")
    parser.add_argument("--timeout", type=float, default=600,
                        help="seconds before a map's run is abandoned (default 600)")
    args = parser.parse_args(argv)

    maps_dir = args.maps.resolve()
    if not maps_dir.is_dir():
        sys.exit(f"realmaps: no maps folder at {maps_dir} (pass --maps DIR; the public maps "
                 f"live outside the repository, in ../shared/maps-public)")
    maps = find_maps(maps_dir)
    if not maps:
        sys.exit(f"realmaps: no *.yaml, *.map, *.png or *.pgm maps under {maps_dir}")

    doc = args.out.resolve()
    thumbs = doc.parent / doc.stem
    thumbs.mkdir(parents=True, exist_ok=True)
    for old in thumbs.glob("*.png"):  # this folder holds only this script's thumbnails
        old.unlink()
    date = subprocess.run(["date", "-u"], check=True, capture_output=True, text=True).stdout.strip()

    with tempfile.TemporaryDirectory(prefix="realmaps-") as tmp:
        tmp = Path(tmp)

        def job(item):
            path, extra = item
            rel = path.relative_to(maps_dir)
            row = run_one(path, extra, rel, maps_dir, tmp, thumbs, args.robots, args.timeout)
            status = "ok" if "run" in row else row["error"]
            print(f"{row['seconds']:6.1f} s  {rel}: {status}", file=sys.stderr, flush=True)
            return row

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            rows = list(pool.map(job, maps))

    write_doc(doc, rows, maps_dir, args.robots, args.jobs, date)
    size = sum(p.stat().st_size for p in thumbs.glob("*.png"))
    print(f"wrote {doc} and {len(list(thumbs.glob('*.png')))} thumbnails "
          f"({size / 1e6:.2f} MB) in {thumbs}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
