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

__all__ = ["bench_cases", "run_bench", "format_bench", "sph_bench", "format_sph_bench", "explicit_cases",
           "explicit_bench", "format_explicit_bench"]

L, D = 48.0, 12.0


def spacing_for(n_nodes: float) -> float:
    """Grid spacing on the 48 x 12 beam giving about ``n_nodes`` nodes: (L/h + 1)(D/h + 1) = n."""
    import math

    a, b, c = n_nodes - 1.0, -(L + D), -L * D  # (n - 1) h^2 - (L + D) h - L D = 0
    return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)


def bench_cases(sizes: Iterable[float], integrations: Iterable[str] | None = None) -> list[dict]:
    """RKPM with each integration (default: every registered scheme) next to FEM P1 and P2."""
    if integrations is None:
        from .integration import schemes

        integrations = tuple(schemes())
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
    from .loader import scene_from_dict
    from .run import run_scene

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
        "direct_solver": _solver_used(case["method"], record["n_dof"] or 0, have_pardiso()),
    }


def _solver_used(method: dict, n_dof: int, pardiso: bool) -> str:
    """The linear solver the method's ``solver`` option selects at this size: an explicit choice as
    given; "auto" is AMG-CG from 1e6 unknowns, else PARDISO for RKPM when installed, else SuperLU
    (the FEM reference's direct solver is always SuperLU)."""
    choice = method.get("solver", "auto")
    if choice != "auto":
        return "superlu" if choice == "direct" else str(choice)
    if n_dof >= 1_000_000:
        return "amg"
    return "pardiso" if pardiso and method.get("name") == "rkpm" else "superlu"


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
            f"{'total':>7s} {'asm/P2':>7s} {'tot/P2':>7s} {'MB':>6s} {'energy err':>10s} {'solver':>8s}")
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
            f"{r['max_rss_mb']:6.0f} {r['energy_error'] or float('nan'):10.2e} {r.get('direct_solver', '-'):>8s}"
        )
    return "\n".join(lines)


# ---- SPH: particle-steps per second on the oscillating plate, next to PySPH ----------------------
#: the PySPH driver (run with the interpreter of a separate venv that has PySPH; not a dependency)
PYSPH_DRIVER = "studies/yardsticks/pysph_oscillating_plate.py"


def plate_thickness_count(n_particles: float) -> int:
    """Particles through the thickness k of the 0.2 x 0.02 plate (dx = 0.02 / k) whose total with
    the 3 clamped layers, 10 k^2 + 3 k, is nearest to ``n_particles``."""
    import math

    k = (-3 + math.sqrt(9 + 40 * n_particles)) / 20
    return max(2, min((math.floor(k), math.ceil(k)), key=lambda m: abs(10 * m * m + 3 * m - n_particles)))


def _run_sph_case(case: dict) -> dict:
    _exit_with_parent()
    from .loader import scene_from_dict
    from .run import run_scene

    k, steps = case["k"], case["steps"]
    dx = 0.02 / k
    dt = 0.5 * 1.3 * dx / 64.85  # half of h / c_p: below the stable step at every resolution

    def scene(n_steps: int) -> dict:
        return {"name": "bench-sph", "problem": {"name": "oscillating_plate"}, "nodes": {"kind": "grid", "spacing": dx},
                "method": {"name": "sph", "formulation": "total_lagrangian"},
                "effects": {"dynamics": {"dt": dt, "t_end": n_steps * dt}},
                "outputs": {"norms": [], "vtu": False, "quantities": False}}

    run_scene(scene_from_dict(scene(5)))  # warm-up: compiled kernels loaded, not timed
    record = run_scene(scene_from_dict(scene(steps)))
    n_total = record["n_nodes"] + 3 * k  # body particles + the clamped layers that the loop also visits
    seconds = record["timings"]["solve"]
    return {"code": "meshverify", "k": k, "n_particles": n_total, "steps": record["dynamics"]["steps"],
            "seconds": seconds, "particle_steps_per_s": n_total * record["dynamics"]["steps"] / seconds,
            "status": record["status"], "error": record.get("error")}


def _run_pysph(python: str, n_particles: int, steps: int, openmp: bool) -> dict:
    import json
    import subprocess
    from pathlib import Path

    driver = Path(__file__).resolve().parents[2] / PYSPH_DRIVER
    cmd = [python, str(driver), "--particles", str(n_particles), "--steps", str(steps), "--scale-dt"]
    if openmp:
        cmd.append("--openmp")
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        return {"code": "pysph", "status": "failed", "error": out.stderr.strip().splitlines()[-1:] or ["?"]}
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["status"] = "ok"
    return row


def sph_bench(sizes: Iterable[float], steps: int | Iterable[int], pysph_python: str | None = None,
              progress: Callable[[dict], None] | None = None) -> list[dict[str, Any]]:
    """Particle-steps per second of total-Lagrangian SPH on the oscillating plate, each size in a fresh
    process, and (given the interpreter of a venv with PySPH) PySPH's own example at the same particle
    count and number of steps, serial and OpenMP, in the same run; rows carry ``vs_pysph`` ratios."""
    sizes = list(sizes)
    steps_list = [steps] * len(sizes) if isinstance(steps, int) else list(steps)
    ctx = mp.get_context("spawn")
    rows = []
    for n, n_steps in zip(sizes, steps_list, strict=True):
        k = plate_thickness_count(n)
        with ctx.Pool(1) as pool:
            ours = pool.apply(_run_sph_case, ({"k": k, "steps": n_steps},))
        rows.append(ours)
        if progress:
            progress(ours)
        if pysph_python:
            for openmp in (False, True):
                theirs = _run_pysph(pysph_python, ours["n_particles"], n_steps, openmp)
                rows.append(theirs)
                if progress:
                    progress(theirs)
                if theirs["status"] == "ok" and ours["status"] == "ok":
                    key = "vs_pysph_openmp" if openmp else "vs_pysph_serial"
                    ours[key] = ours["particle_steps_per_s"] / theirs["particle_steps_per_s"]
    return rows


def format_sph_bench(rows: list[dict]) -> str:
    head = f"{'code':15s} {'particles':>9s} {'steps':>6s} {'seconds':>8s} {'p-steps/s':>10s} {'x PySPH':>15s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        if r.get("status") != "ok":
            lines.append(f"{r.get('code', '?'):12s} failed: {r.get('error')}")
            continue
        code = r["code"] + (" (OpenMP)" if r.get("openmp") else "")
        ratio = ""
        if "vs_pysph_serial" in r:
            ratio = f"{r['vs_pysph_serial']:.1f} / {r.get('vs_pysph_openmp', float('nan')):.1f}"
        lines.append(f"{code:15s} {r['n_particles']:9d} {r['steps']:6d} {r['seconds']:8.2f} "
                     f"{r['particle_steps_per_s']:10.3g} {ratio:>15s}")
    lines.append("x PySPH: meshverify's particle-steps/s over PySPH serial / OpenMP at the same count and steps")
    return "\n".join(lines)


# ---- explicit: node-steps per second on the Taylor bar (issue 14) --------------------------------
#: the Taylor bar's effects for the explicit bench (the scene of studies/taylor_bar.toml)
TAYLOR_EFFECTS = {"plasticity": {"yield_stress": 0.4e9, "hardening": 0.1e9},
                  "contact": {"point": [0.0, 0.0], "normal": [0.0, 1.0]}}
R0, L0 = 3.2e-3, 32.4e-3


def taylor_spacing_for(n_nodes: float) -> float:
    """Grid spacing giving about ``n_nodes`` nodes on the R0 x L0 bar: (R0/h + 1)(L0/h + 1) = n."""
    import math

    a, b, c = n_nodes - 1.0, -(R0 + L0), -R0 * L0
    return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)


def explicit_cases(sizes: Iterable[float], integrations: Iterable[str] | None = None,
                   t_end: float = 2e-6) -> list[dict]:
    """Per size: explicit RKPM with each integration and the FEM reference (axisymmetric), SPH-TL
    (plane strain: meshverify's SPH is 2D Cartesian), all on the grid of the same spacing, each run
    for the first ``t_end`` seconds of the impact (the step count follows from the stable step)."""
    integrations = tuple(integrations) if integrations is not None else ("dni", "scni", "mscni", "gauss")
    cases = []
    for n in sizes:
        h = taylor_spacing_for(n)
        for integ in integrations:
            method = {"name": "rkpm", "integration": integ}
            if integ == "mscni":
                method["stabilization"] = 0.01
            if integ == "gauss":
                method["order"] = 2
            cases.append({"size": n, "label": f"rkpm-{integ}", "spacing": h, "method": method, "axisymmetric": True,
                          "t_end": t_end})
        cases.append({"size": n, "label": "fem-Q1", "spacing": h, "method": {"name": "fem", "element": "Q1"},
                      "axisymmetric": True, "t_end": t_end})
        cases.append({"size": n, "label": "sph-tl (plane)", "spacing": h, "method": {"name": "sph"},
                      "axisymmetric": False, "t_end": t_end})
    return cases


def _run_explicit_case(case: dict) -> dict:
    _exit_with_parent()
    from .loader import scene_from_dict
    from .run import run_scene

    def scene(spacing: float, t_end: float) -> dict:
        return {"name": f"bench-{case['label']}",
                "problem": {"name": "taylor_bar", "axisymmetric": case["axisymmetric"]},
                "nodes": {"kind": "grid", "spacing": spacing}, "method": case["method"],
                "effects": {"dynamics": {"cfl": 0.9, "t_end": t_end}, **TAYLOR_EFFECTS},
                "outputs": {"norms": [], "vtu": False}}

    run_scene(scene_from_dict(scene(0.8e-3, 0.2e-6)))  # warm-up: compiled kernels loaded, not timed
    record = run_scene(scene_from_dict(scene(case["spacing"], case["t_end"])))
    row = {k: case[k] for k in ("size", "label", "spacing", "t_end")}
    row.update(status=record["status"], error=record.get("error"), n_nodes=record["n_nodes"],
               max_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    if record["status"] != "ok":
        return row
    dyn = record.get("dynamics") or {}
    t = record["timings"]
    # the time stepping alone: the "solve" phase, which every explicit method spends in the integrator
    # (its effect timings split it differently: SPH's dynamics includes its plasticity and contact
    # terms, RKPM's and FEM's do not), so setup (shape functions, operators) is reported separately
    stepping = t.get("solve", 0.0)
    row.update(steps=int(dyn.get("steps", 0)), stepping_s=stepping, total_s=t["total"],
               setup_s=t["total"] - stepping)
    row["node_steps_per_s"] = row["n_nodes"] * row["steps"] / stepping if stepping > 0 else None
    return row


def explicit_bench(cases: list[dict], progress: Callable[[dict], None] | None = None) -> list[dict[str, Any]]:
    """Run each case in a fresh process (spawn), one after the other; rows carry ``vs_scni``, the
    node-steps/s against explicit RKPM SCNI at the same size in this run."""
    ctx = mp.get_context("spawn")
    rows = []
    for case in cases:
        with ctx.Pool(1) as pool:
            rows.append(pool.apply(_run_explicit_case, (case,)))
        if progress:
            progress(rows[-1])
    for row in rows:
        ref = next((r for r in rows if r["size"] == row["size"] and r["label"] == "rkpm-scni"), None)
        if ref and ref.get("node_steps_per_s") and row.get("node_steps_per_s"):
            row["vs_scni"] = row["node_steps_per_s"] / ref["node_steps_per_s"]
    return rows


def format_explicit_bench(rows: list[dict]) -> str:
    head = (f"{'case':15s} {'nodes':>7s} {'steps':>6s} {'setup s':>8s} {'steps s':>8s} {'node-steps/s':>12s} "
            f"{'x SCNI':>7s} {'MB':>6s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r.get("status") != "ok":
            lines.append(f"{r['label']:15s} failed: {r.get('error')}")
            continue
        lines.append(f"{r['label']:15s} {r['n_nodes']:7d} {r['steps']:6d} {r['setup_s']:8.2f} {r['stepping_s']:8.2f} "
                     f"{r['node_steps_per_s']:12.3g} {r.get('vs_scni', float('nan')):7.2f} {r['max_rss_mb']:6.0f}")
    lines.append("Taylor bar (axisymmetric; SPH-TL in plane strain), first t_end of the impact; node-steps/s = nodes x "
                 "steps / seconds of time stepping (the solve phase: the integrator with its plasticity and contact "
                 "terms); x SCNI: against explicit RKPM SCNI at the same size in this run")
    return "\n".join(lines)
