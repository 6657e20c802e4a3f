"""What accuracy costs in time: RKPM phases next to scikit-fem on the same problem, in one run.

Each case is one ``run_scene`` of the Timoshenko beam (2D elasticity, Nitsche/Dirichlet on the
clamped edge) in its own process, so that its peak memory (ru_maxrss) is its own. For every node
count: RKPM with each integration on the grid of that spacing, FEM P1 on the same nodes (same
unknowns) and FEM P2 at twice the spacing (about the same unknowns). Ratios are formed inside
the run, never against figures from elsewhere.
"""

from __future__ import annotations

import multiprocessing as mp
import resource
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["bench_cases", "run_bench", "format_bench"]

L, D = 48.0, 12.0


def spacing_for(n_nodes: float) -> float:
    """Grid spacing on the 48 x 12 beam giving about ``n_nodes`` nodes: (L/h + 1)(D/h + 1) = n."""
    import math

    a, b, c = n_nodes - 1.0, -(L + D), -L * D  # (n - 1) h^2 - (L + D) h - L D = 0
    return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)


def bench_cases(sizes: Iterable[float], integrations: Iterable[str] = ("scni", "gauss", "dni", "mscni")) -> list[dict]:
    cases = []
    for n in sizes:
        h = spacing_for(n)
        for integration in integrations:
            cases.append({"size": n, "label": f"rkpm-{integration}", "spacing": h,
                          "method": {"name": "rkpm", "integration": integration, "support": 2.0}})
        cases.append({"size": n, "label": "fem-P1", "spacing": h, "method": {"name": "fem", "element": "P1"}})
        cases.append({"size": n, "label": "fem-P2", "spacing": 2 * h, "method": {"name": "fem", "element": "P2"}})
    return cases


def _exit_with_parent() -> None:
    """A worker must not outlive the bench that started it (it would skew later timings)."""
    import os
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_case(case: dict) -> dict:
    _exit_with_parent()
    from .linalg import have_pardiso
    from .run import run_scene
    from .scene import scene_from_dict

    # warm-up on a coarse grid so that compiled kernels (numba) are loaded before the timed run
    run_scene(scene_from_dict({"problem": {"name": "timoshenko_beam"}, "nodes": {"kind": "grid", "spacing": 4.0},
                               "method": case["method"], "outputs": {"norms": [], "vtu": False}}))
    scene = scene_from_dict({
        "name": f"bench-{case['label']}",
        "problem": {"name": "timoshenko_beam"},
        "nodes": {"kind": "grid", "spacing": case["spacing"]},
        "method": case["method"],
        "outputs": {"norms": ["energy"], "vtu": False},
    })
    record = run_scene(scene)
    return {
        **{k: case[k] for k in ("size", "label", "spacing")},
        "status": record["status"],
        "error": record.get("error"),
        "n_nodes": record["n_nodes"],
        "n_dof": record["n_dof"],
        "energy_error": record["errors"].get("energy"),
        "timings": record["timings"],
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "direct_solver": "pardiso" if have_pardiso() else "superlu",
    }


def run_bench(cases: list[dict], progress: Callable[[int, int, dict], None] | None = None) -> list[dict[str, Any]]:
    """Run each case in a fresh process (spawn); returns one row per case."""
    ctx = mp.get_context("spawn")
    rows = []
    for i, case in enumerate(cases):
        with ctx.Pool(1) as pool:
            rows.append(pool.apply(_run_case, (case,)))
        if progress:
            progress(i + 1, len(cases), rows[-1])
    _ratios(rows)
    return rows


def _ratios(rows: list[dict]) -> None:
    """Per size: assembly (shape functions + integration + assembly) and total against FEM P2."""
    for row in rows:
        ref = next((r for r in rows if r["size"] == row["size"] and r["label"] == "fem-P2"), None)
        t = row["timings"]
        row["assembly"] = t.get("nodes", 0) + t.get("neighbors", 0) + t.get("shape", 0) + t.get("assemble", 0)
        if ref and ref["status"] == "ok":
            rt = ref["timings"]
            ref_asm = rt.get("nodes", 0) + rt.get("shape", 0) + rt.get("assemble", 0)
            row["assembly_vs_p2"] = row["assembly"] / ref_asm if ref_asm else None
            ref_total = ref_asm + rt.get("solve", 0)
            row["total_vs_p2"] = (row["assembly"] + t.get("solve", 0)) / ref_total if ref_total else None


def format_bench(rows: list[dict]) -> str:
    head = (f"{'case':12s} {'nodes':>8s} {'dofs':>8s} {'neighb':>7s} {'shape':>7s} {'assem':>7s} {'solve':>7s} "
            f"{'total':>7s} {'asm/P2':>7s} {'tot/P2':>7s} {'MB':>6s} {'energy err':>10s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['label']:12s} failed: {r['error']}")
            continue
        t = r["timings"]
        solve_asm = r["assembly"] + t.get("solve", 0)
        lines.append(
            f"{r['label']:12s} {r['n_nodes']:8d} {r['n_dof']:8d} {t.get('neighbors', 0):7.2f} {t.get('shape', 0):7.2f} "
            f"{t.get('assemble', 0):7.2f} {t.get('solve', 0):7.2f} {solve_asm:7.2f} "
            f"{r.get('assembly_vs_p2') or float('nan'):7.2f} {r.get('total_vs_p2') or float('nan'):7.2f} "
            f"{r['max_rss_mb']:6.0f} {r['energy_error'] or float('nan'):10.2e}"
        )
    return "\n".join(lines)
