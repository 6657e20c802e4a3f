"""Linear solvers on the RKPM SCNI Timoshenko-beam stiffness at growing node counts (issue 12 item 5).

    python studies/solver_scaling.py            # 2.5e4, 1e5, 2.5e5 nodes (about 15 min on 2 cores)
    python studies/solver_scaling.py --quick    # 2e3 and 5e3 nodes (under a minute)

For each size: K, f and the nodes are assembled once (in a child process) and saved; then each
solver runs in its own spawned process that loads them, so the peak RSS of a row is that solver's
(with K loaded, about 12 bytes per nonzero). Then the whole run (``run_scene``, method.solver =
auto) is timed end to end in a process of its own. Writes reports/benchmarks/solver_scaling.md
and .json atomically (``meshverify.atomic``). The rule these figures justify is
``meshverify.linalg.choose_spd_solver``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "reports" / "benchmarks" / "solver_scaling"

FULL_SIZES = (25_000, 100_000, 250_000)
QUICK_SIZES = (2_000, 5_000)
SOLVERS = ("cholmod", "pardiso", "superlu", "amg")
#: skip SuperLU where its extrapolated peak exceeds this (GB)
SUPERLU_SKIP_GB = 14.0
#: skip AMG-CG above this many nodes (its time grows past 10 min: about 165 iterations at 2.5e4 nodes)
AMG_MAX_NODES = 100_000


class _Captured(BaseException):
    pass


def _scene(n_nodes: float, solver: str = "auto", norms=()):
    from meshverify.bench import spacing_for
    from meshverify.loader import scene_from_dict

    return scene_from_dict({"problem": {"name": "timoshenko_beam"},
                            "nodes": {"kind": "grid", "spacing": spacing_for(n_nodes)},
                            "method": {"name": "rkpm", "integration": "scni", "solver": solver},
                            "outputs": {"norms": list(norms), "vtu": False}})


def _rss_gb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # KB on Linux


def _build(n_nodes: float, folder: str, conn) -> None:
    """Assemble the SCNI system and save K, f and the nodes in ``folder``."""
    import numpy as np
    import scipy.sparse as sp

    import meshverify.rk.method as rk
    from meshverify.run import run_scene

    def grab(K, f, solver, points=None):
        sp.save_npz(os.path.join(folder, "K.npz"), sp.csr_matrix(K), compressed=False)
        np.savez(os.path.join(folder, "fx.npz"), f=f, points=points)
        raise _Captured

    rk._solve_linear = grab
    t = time.perf_counter()
    try:
        run_scene(_scene(n_nodes))
    except _Captured:
        pass
    conn.send({"build_s": time.perf_counter() - t})


def _solve(folder: str, solver: str, conn) -> None:
    """Time one solver on the saved system: setup (ordering + factor, or AMG hierarchy) and solve."""
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from meshverify import linalg

    K = sp.load_npz(os.path.join(folder, "K.npz")).tocsr()
    d = np.load(os.path.join(folder, "fx.npz"))
    f, points = d["f"], d["points"]
    row = {"solver": solver, "iterations": None}
    t0 = time.perf_counter()
    if solver == "cholmod":
        import cvxopt
        import cvxopt.cholmod as cholmod

        perm = linalg._dof_ordering(K, points)
        L = sp.tril(K, format="coo")
        A = cvxopt.spmatrix(L.data, L.row.astype(np.int64), L.col.astype(np.int64), K.shape)
        del L
        cholmod.options["supernodal"] = 2
        F = cholmod.symbolic(A, p=cvxopt.matrix(perm.tolist(), tc="i"), uplo="L")
        cholmod.numeric(A, F)
        del A
        t1 = time.perf_counter()
        xm = cvxopt.matrix(f.reshape(-1, 1).copy())
        cholmod.solve(F, xm)
        x = np.array(xm).ravel()
    elif solver == "pardiso":
        import pypardiso

        ps = pypardiso.PyPardisoSolver(mtype=2)
        U = sp.triu(K, format="csr")
        ps.factorize(U)
        t1 = time.perf_counter()
        x = ps.solve(U, f)
    elif solver == "superlu":
        A = sp.csc_matrix(K)
        lu = spla.splu(A, permc_spec=linalg.superlu_ordering(A))
        row["ordering"] = linalg.superlu_ordering(A)
        t1 = time.perf_counter()
        x = lu.solve(f)
    elif solver == "amg":
        import pyamg

        n = len(points)
        nc = K.shape[0] // n
        perm = (np.arange(n)[:, None] + n * np.arange(nc)[None, :]).ravel()
        Ai = sp.bsr_matrix(K[perm][:, perm], blocksize=(nc, nc))
        ml = pyamg.smoothed_aggregation_solver(
            Ai, B=linalg._rigid_modes(points, nc), symmetry="symmetric", max_coarse=500,
            aggregate=[("predefined", {"AggOp": linalg._amg_aggregates(points)})] + ["standard"] * 20)
        t1 = time.perf_counter()
        res: list[float] = []
        y = ml.solve(f[perm], tol=linalg.AMG_TOL, accel="cg", maxiter=linalg.AMG_MAXITER, residuals=res)
        x = np.empty_like(y)
        x[perm] = y
        row.update(iterations=len(res) - 1, levels=len(ml.levels), operator_complexity=ml.operator_complexity())
    else:
        raise ValueError(solver)
    t2 = time.perf_counter()
    np.save(os.path.join(folder, f"x_{solver}.npy"), x)
    row.update(setup_s=t1 - t0, solve_s=t2 - t1,
               residual=float(np.linalg.norm(K @ x - f) / np.linalg.norm(f)), peak_rss_gb=_rss_gb())
    conn.send(row)


def _end_to_end(n_nodes: float, conn) -> None:
    from meshverify import linalg
    from meshverify.run import run_scene

    t = time.perf_counter()
    rec = run_scene(_scene(n_nodes, "auto", ["energy"]))
    conn.send({"status": rec["status"], "error": rec.get("error"), "n_dof": rec["n_dof"],
               "energy_error": rec["errors"].get("energy"), "wall_s": time.perf_counter() - t,
               "timings": rec["timings"], "peak_rss_gb": _rss_gb(),
               "solver": linalg.choose_spd_solver("auto", rec["n_dof"] or 0)})


def _in_child(target, *args) -> dict:
    ctx = mp.get_context("spawn")
    here, there = ctx.Pipe(duplex=False)
    p = ctx.Process(target=target, args=(*args, there))
    p.start()
    there.close()
    try:
        out = here.recv()
    except EOFError:
        out = {"failed": f"child exited with code {p.join() or p.exitcode}"}
    p.join()
    return out


def _available(solver: str) -> bool:
    from meshverify import linalg

    return {"cholmod": linalg.have_cholmod, "pardiso": linalg.have_pardiso}.get(solver, lambda: True)()


def run(sizes, amg_max_nodes: float) -> dict:
    import numpy as np
    import scipy.sparse as sp

    rows, e2e, notes = [], [], []
    superlu_mem: list[tuple[int, float]] = []
    for n_nodes in sizes:
        folder = tempfile.mkdtemp(prefix="solver_scaling_")
        try:
            built = _in_child(_build, n_nodes, folder)
            K = sp.load_npz(os.path.join(folder, "K.npz"))
            n_dof, nnz = K.shape[0], K.nnz
            del K
            n_pts = len(np.load(os.path.join(folder, "fx.npz"))["points"])
            print(f"{n_pts} nodes, {n_dof} dofs, nnz {nnz}: built in {built['build_s']:.1f} s", flush=True)
            xs = {}
            for solver in SOLVERS:
                base = {"nodes": n_pts, "dofs": n_dof, "nnz": nnz}
                if not _available(solver):
                    continue
                if solver == "superlu" and superlu_mem:
                    est = _extrapolate(superlu_mem, n_dof)
                    if est > SUPERLU_SKIP_GB:
                        notes.append(f"SuperLU skipped at {n_pts} nodes: extrapolated peak {est:.0f} GB "
                                     f"> {SUPERLU_SKIP_GB:.0f} GB")
                        rows.append({**base, "solver": solver, "skipped": f"est. {est:.0f} GB"})
                        print("  " + notes[-1], flush=True)
                        continue
                if solver == "amg" and n_pts > amg_max_nodes:
                    notes.append(f"AMG-CG skipped at {n_pts} nodes (above --amg-max-nodes {amg_max_nodes:g})")
                    rows.append({**base, "solver": solver, "skipped": "time"})
                    print("  " + notes[-1], flush=True)
                    continue
                load = os.getloadavg()[0]
                row = {**base, **_in_child(_solve, folder, solver), "load_before": load}
                if "failed" not in row:
                    xs[solver] = np.load(os.path.join(folder, f"x_{solver}.npy"))
                    if solver == "superlu":
                        superlu_mem.append((n_dof, row["peak_rss_gb"]))
                rows.append(row)
                print("  " + _line(row), flush=True)
            ref = "superlu" if "superlu" in xs else "cholmod" if "cholmod" in xs else None
            for row in rows:
                if row["nodes"] == n_pts and row["solver"] in xs and ref:
                    x, r = xs[row["solver"]], xs[ref]
                    row["rel_diff"] = float(np.linalg.norm(x - r) / np.linalg.norm(r))
                    row["reference"] = ref
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        load = os.getloadavg()[0]
        e = {"nodes": n_pts, **_in_child(_end_to_end, n_nodes), "load_before": load}
        e2e.append(e)
        print(f"  end to end (auto = {e.get('solver')}): {e.get('wall_s', 0):.1f} s, "
              f"{e.get('peak_rss_gb', 0):.2f} GB, energy error {e.get('energy_error')}", flush=True)
    return {"rows": rows, "end_to_end": e2e, "notes": notes}


def _extrapolate(points: list[tuple[int, float]], n: int) -> float:
    """Peak memory at n unknowns from the measured (unknowns, GB): a power law through the last
    two points (through the last one with exponent 1.2 when there is only one)."""
    import math

    (n1, m1) = points[-1]
    k = 1.2
    if len(points) > 1:
        (n0, m0) = points[-2]
        k = math.log(m1 / m0) / math.log(n1 / n0)
    return m1 * (n / n1) ** k


def _line(r: dict) -> str:
    if "failed" in r:
        return f"{r['solver']}: {r['failed']}"
    it = "-" if r.get("iterations") is None else str(r["iterations"])
    return (f"{r['solver']:8s} setup {r['setup_s']:7.1f} s  solve {r['solve_s']:7.2f} s  it {it:>4s}  "
            f"rss {r['peak_rss_gb']:5.2f} GB  resid {r['residual']:.1e}  (load {r['load_before']:.2f})")


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def markdown(data: dict) -> str:
    m = data["machine"]
    out = ["# Linear solvers on RKPM SCNI (Timoshenko beam)", "",
           "Generated by `studies/solver_scaling.py`; do not edit by hand. The size rule these figures "
           "justify is `meshverify.linalg.choose_spd_solver` (the `method.solver = \"auto\"` of RKPM).", "",
           f"- command: `{data['command']}`",
           f"- machine: {m['cores']} cores, {m['mem_gb']:.0f} GB, Python {m['python']}; "
           f"load average {m['load_before'][0]:.2f} / {m['load_before'][1]:.2f} / {m['load_before'][2]:.2f} before, "
           f"{m['load_after'][0]:.2f} / {m['load_after'][1]:.2f} / {m['load_after'][2]:.2f} after "
           f"(1 / 5 / 15 min; the machine is shared, so times carry that load)",
           f"- optional solvers present: cvxopt (CHOLMOD) {m['cvxopt']}, pypardiso {m['pypardiso']}",
           f"- wall time of the study: {data['wall_s']:.0f} s", "",
           "Each solver ran in its own spawned process that loaded K (peak RSS includes K, about 12 bytes "
           "per nonzero). setup: ordering + factorisation (CHOLMOD: nested dissection from the nodes, "
           "supernodal Cholesky; SuperLU: LU with `superlu_ordering`) or the AMG hierarchy (3 x 3-node "
           "geometric aggregates, rigid-body modes, CG to relative residual "
           f"{data['amg_tol']:.0e}). rel. diff: |x - x_ref| / |x_ref| against the reference solver.", "",
           "| nodes | dofs | nnz | solver | setup s | solve s | iterations | peak RSS GB | rel. residual | "
           "rel. diff (ref) | load before |",
           "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in data["rows"]:
        if "skipped" in r or "failed" in r:
            out.append(f"| {r['nodes']} | {r['dofs']} | {r['nnz']} | {r['solver']} | skipped "
                       f"({r.get('skipped') or r.get('failed')}) | | | | | | |")
            continue
        diff = "-" if "rel_diff" not in r else f"{r['rel_diff']:.1e} ({r['reference']})"
        out.append(f"| {r['nodes']} | {r['dofs']} | {r['nnz']} | {r['solver']} | {r['setup_s']:.1f} | "
                   f"{r['solve_s']:.2f} | {_fmt(r.get('iterations'), 'd')} | {r['peak_rss_gb']:.2f} | "
                   f"{r['residual']:.1e} | {diff} | {r['load_before']:.2f} |")
    out += ["", "## End to end (`run_scene`, method.solver = auto)", "",
            "| nodes | dofs | auto picks | status | wall s | solve s | peak RSS GB | energy error | load before |",
            "|---:|---:|---|---|---:|---:|---:|---:|---:|"]
    for e in data["end_to_end"]:
        if "failed" in e:
            out.append(f"| {e['nodes']} | | | {e['failed']} | | | | | |")
            continue
        out.append(f"| {e['nodes']} | {e['n_dof']} | {e['solver']} | {e['status']} | {e['wall_s']:.1f} | "
                   f"{e['timings'].get('solve', float('nan')):.1f} | {e['peak_rss_gb']:.2f} | "
                   f"{_fmt(e['energy_error'], '.6e')} | {e['load_before']:.2f} |")
    if data["notes"]:
        out += ["", "## Notes", ""] + [f"- {n}" for n in data["notes"]]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2e3 and 5e3 nodes only (under a minute)")
    ap.add_argument("--amg-max-nodes", type=float, default=AMG_MAX_NODES, help="largest size AMG-CG is run at")
    ap.add_argument("--out", type=Path, default=OUT, help="report path without suffix")
    args = ap.parse_args(argv)
    import platform

    from meshverify import linalg
    from meshverify.atomic import atomic_path, write_json_atomic

    t0 = time.perf_counter()
    before = os.getloadavg()
    data = run(QUICK_SIZES if args.quick else FULL_SIZES, args.amg_max_nodes)
    data.update(
        command="python " + " ".join([os.path.relpath(sys.argv[0], ROOT) if sys.argv[0] else "-"] + sys.argv[1:]),
        wall_s=time.perf_counter() - t0, amg_tol=linalg.AMG_TOL,
        machine={"cores": os.cpu_count(), "python": platform.python_version(),
                 "mem_gb": os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9,
                 "load_before": before, "load_after": os.getloadavg(),
                 "cvxopt": linalg.have_cholmod(), "pypardiso": linalg.have_pardiso()})
    out = Path(args.out)
    write_json_atomic(out.with_suffix(".json"), data)
    with atomic_path(out.with_suffix(".md")) as tmp:
        tmp.write_text(markdown(data))
    print(f"wrote {out.with_suffix('.md')} and .json ({data['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
