"""How long every shipped scene takes: CPU seconds cold and warm, measured (issue 28).

For each ``scenes/*/*.toml`` a fresh Python process loads meshverify, runs the scene once with the
command its header names (``run``; ``modes`` for a free body) (cold:
the process's CPU time from its start, so imports, numba's cache load and compilation count) and
once more in the same process (warm: the second run's CPU time alone, what a study's later runs
pay). CPU time, not wall time, so the figures hold on a busy machine; the wall seconds are recorded
beside them. Writes ``reports/scene_times/scene_times.json`` and ``scene_times.md`` (atomically);
``tests/test_scene_times.py`` checks that every scene's header states a time within 2x of the
table's cold figure.

    python studies/scene_times.py [--jobs 2] [--only NAME ...]   # about 10 minutes with 2 jobs
    python studies/scene_times.py --headers    # write each scene's "# Time:" line from the table

Each scene runs with ``outputs.vtu = false`` (the time of a run, not of writing its file) and a
600 s limit; a scene that fails or times out is a row with its error, never a silent gap.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "scene_times"
LIMIT = 600.0

_CHILD = r"""
import time
w0 = time.perf_counter()  # cold wall from the process's first line, as its CPU time counts from its start
import json, resource, sys
from pathlib import Path
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
from meshverify.loader import read_toml, resolve_paths, scene_from_dict
from meshverify.run import run_scene
path = Path(sys.argv[1])
data = resolve_paths(read_toml(path, "scene"), path.parent)
data.setdefault("outputs", {})["vtu"] = False  # the run's time, not the file's
scene = scene_from_dict(data, source=str(path))
if scene.build_problem().free_floating:  # a free body: its command is `meshverify modes`
    from meshverify.api import modes
    def run_scene(s):
        return {"status": "ok", "n_spurious": modes(s)["n_spurious"]}
from meshverify.errors import SceneError
def attempt():
    try:
        return run_scene(scene)
    except SceneError as exc:  # a scene that shows a refusal: the refusal is what it runs
        return {"status": "refused", "error": str(exc)}
first = attempt()
cold, w1 = cpu(), time.perf_counter()
second = attempt()
warm, w2 = cpu() - cold, time.perf_counter()
print(json.dumps({"status": first["status"], "error": first.get("error"), "cold_cpu_s": cold, "warm_cpu_s": warm,
                  "cold_wall_s": w1 - w0, "warm_wall_s": w2 - w1}))
"""


def measure(path: Path) -> dict:
    """One scene's row: cold and warm CPU seconds (and wall), or the error."""
    rel = path.relative_to(ROOT).as_posix()
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True,
                              timeout=LIMIT, cwd=path.parent)
    except subprocess.TimeoutExpired:
        return {"scene": rel, "status": "timeout", "error": f"past {LIMIT:.0f} s"}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"scene": rel, "status": "error", "error": tail, "seconds": time.perf_counter() - t0}
    return {"scene": rel, **json.loads(lines[-1])}


def write(rows: list[dict]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    meta = {"command": "python studies/scene_times.py " + " ".join(sys.argv[1:]), "cpus": os.cpu_count(),
            "load_end": load, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "rows": rows}
    tmp = OUT / "scene_times.json.tmp"
    tmp.write_text(json.dumps(meta, indent=1))
    tmp.replace(OUT / "scene_times.json")
    lines = ["# How long each shipped scene takes", "",
             f"Written by `{meta['command']}` on {meta['created']} ({meta['cpus']} cores, 1-minute load "
             f"{load:.1f} at the end). Cold: the CPU seconds of a fresh process that runs the scene once "
             "(imports, numba cache load and compilation included); warm: the CPU seconds of a second run in "
             "that process. CPU time, so a busy machine does not inflate it; wall seconds beside.", "",
             "| scene | status | cold CPU [s] | warm CPU [s] | cold wall [s] | warm wall [s] |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if "cold_cpu_s" in r:
            lines.append(f"| {r['scene']} | {r['status']} | {r['cold_cpu_s']:.1f} | {r['warm_cpu_s']:.1f} | "
                         f"{r['cold_wall_s']:.1f} | {r['warm_wall_s']:.1f} |")
        else:
            lines.append(f"| {r['scene']} | {r.get('status')}: {r.get('error')} | - | - | - | - |")
    tmp = OUT / "scene_times.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(OUT / "scene_times.md")


#: the header line a scene states its time on, and how tests read it back
TIME_LINE = "# Time: about {cold} of CPU cold, {warm} warm (studies/scene_times.py)"


def _seconds(x: float) -> str:
    """A measured time as a header prints it: 0.4 s, 3 s, 45 s, 2.5 min."""
    if x < 1:
        return f"{x:.1f} s"
    if x < 100:
        return f"{x:.0f} s"
    return f"{x / 60:.1f} min"


def write_headers() -> int:
    """Put (or replace) the "# Time:" line of every scene in the table, as its header comment's last line."""
    rows = json.loads((OUT / "scene_times.json").read_text())["rows"]
    changed = 0
    for r in rows:
        if "cold_cpu_s" not in r:
            continue
        path = ROOT / r["scene"]
        lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("# Time:")]
        line = TIME_LINE.format(cold=_seconds(r["cold_cpu_s"]), warm=_seconds(r["warm_cpu_s"]))
        at = next((i for i, ln in enumerate(lines) if not ln.startswith("#")), len(lines))
        lines.insert(at, line)  # the last line of the header comment
        path.write_text("\n".join(lines) + "\n")
        changed += 1
    print(f"wrote the time line of {changed} scenes")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--only", nargs="*", help="scene paths relative to scenes/ (default: every scene)")
    p.add_argument("--headers", action="store_true", help="write each scene's time line from the last table")
    args = p.parse_args(argv)
    if args.headers:
        return write_headers()
    paths = sorted((ROOT / "scenes").glob("*/*.toml"))
    if args.only:
        paths = [ROOT / "scenes" / s for s in args.only]
    rows: list[dict] = []
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for k, row in enumerate(pool.map(measure, paths), 1):
            print(f"[{k}/{len(paths)}] {row['scene']}: {row.get('status')} "
                  f"cold {row.get('cold_cpu_s', float('nan')):.1f} s, warm {row.get('warm_cpu_s', float('nan')):.1f} s",
                  flush=True)
            rows.append(row)
    if args.only and (OUT / "scene_times.json").exists():  # a partial run updates the table's rows
        kept = {r["scene"]: r for r in json.loads((OUT / "scene_times.json").read_text())["rows"]}
        kept.update({r["scene"]: r for r in rows})
        rows = [kept[k] for k in sorted(kept)]
    write(rows)
    print(f"wrote {OUT / 'scene_times.md'}")
    return 0 if all("cold_cpu_s" in r for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
