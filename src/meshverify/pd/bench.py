"""Bond updates per second of the PMB force kernel: numba (parallel over particles, CSR) next to a
plain vectorised numpy version, measured in the same run on the same bonds.

A bond update is one directed bond's contribution to its particle's force: stretch
s = (|xi + eta| - |xi|)/|xi| and f_i += c s M V_j (every bond is evaluated from both ends, as the
solver does). The compiled kernel reads 12 bytes per bond (int32 neighbour index, float64
coefficient; |xi| is recomputed from the reference positions), the numpy version gathers, computes
per bond and scatters with np.bincount (two numpy versions are timed, the same formula and the
textbook one, and the faster is the baseline). Each row also records the numba thread count and the
1-minute load average before and after the timings (``os.getloadavg``): the step is memory-bound
and shares the two cores with whatever else runs. The lattice is 2D with m = 3 (42 bonds per
interior particle: every cell that overlaps the horizon, with its exact partial volume), u random
and small.
Run ``python -m meshverify.pd.bench [n_bonds ...]`` (about 1 minute for 1e5, 1e6 and 1e7 bonds);
tests only check that both versions give the same forces, never the time.
"""

from __future__ import annotations

import os
import sys
import time

import numba
import numpy as np

from .bonds import build_bonds
from .compiled import NO_FLAGS, pmb_kernel

__all__ = ["lattice_bonds", "numpy_pmb_forces", "numpy_textbook_forces", "bench_bonds", "format_bench"]


def lattice_bonds(n_bonds: float, m: float = 3.0, seed: int = 0):
    """A square lattice with about ``n_bonds`` directed bonds: x (n, 2), u (n, 2), bonds, coef (nb,)."""
    per = 40.0 if m == 3.0 else np.pi * (m + 0.7) ** 2
    side = max(4, int(round(np.sqrt(n_bonds / per))))
    g = (np.arange(side) + 0.5) / side
    X, Y = np.meshgrid(g, g, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel()])
    dx = 1.0 / side
    bonds = build_bonds(x, dx, m * dx)
    rng = np.random.default_rng(seed)
    u = 1e-3 * dx * rng.standard_normal(x.shape)
    coef = np.full(bonds.n_bonds, 1.0) * bonds.volume
    return x, u, bonds, coef


def numpy_pmb_forces(x: np.ndarray, u: np.ndarray, owner: np.ndarray, indices: np.ndarray, length: np.ndarray,
                     coef: np.ndarray) -> np.ndarray:
    """The same PMB force density (n, 2) as ``compiled.pmb_kernel(2, False)``, vectorised over bonds with numpy
    (per-component gathers, in-place bond arithmetic, np.bincount per component), with the stored
    bond lengths (nb,): e = (2 xi.eta + eta.eta) / (|xi + eta| + |xi|),
    f_i = sum_b coef_b e_b / (|xi| |xi + eta|) (xi + eta). Agrees with the kernel to about 1e-16."""
    n = len(x)
    x0, x1, u0, u1 = (np.ascontiguousarray(a) for a in (x[:, 0], x[:, 1], u[:, 0], u[:, 1]))
    e0 = x0[indices]
    e0 -= x0[owner]
    e1 = x1[indices]
    e1 -= x1[owner]
    h0 = u0[indices]
    h0 -= u0[owner]
    h1 = u1[indices]
    h1 -= u1[owner]
    num = e0 * h0
    num += e1 * h1
    num *= 2.0
    num += h0 * h0
    num += h1 * h1
    d0, d1 = e0, e1
    d0 += h0
    d1 += h1
    r = d0 * d0
    r += d1 * d1
    np.sqrt(r, out=r)
    den = r + length
    den *= length
    den *= r
    cs = coef * num
    cs /= den
    return np.column_stack([np.bincount(owner, cs * d0, minlength=n), np.bincount(owner, cs * d1, minlength=n)])


def numpy_textbook_forces(x: np.ndarray, u: np.ndarray, owner: np.ndarray, indices: np.ndarray,
                          length: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """The textbook numpy PMB forces (n, 2): y = x + u, d = y_j - y_i, s = (|d| - |xi|) / |xi|,
    f_i = sum_b coef_b s_b d / |d| (fewer operations than ``numpy_pmb_forces``, so the faster
    baseline; it differs from the kernel by the cancellation of |d| - |xi|, about 1e-11 here)."""
    y = x + u
    d = y[indices] - y[owner]
    r = np.sqrt(np.einsum("bi,bi->b", d, d))
    cs = coef * (r - length) / (length * r)
    n = len(x)
    return np.column_stack([np.bincount(owner, cs * d[:, 0], minlength=n),
                            np.bincount(owner, cs * d[:, 1], minlength=n)])


def _best(fn, args: tuple, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def bench_bonds(sizes=(1e5, 1e6, 1e7), repeats: int = 5) -> list[dict]:
    """One row per size: bonds, particles, seconds per force evaluation and bond updates per second
    for numba and numpy, and their ratio (the best of ``repeats`` timings, after a warm-up).

    ``numpy_s`` is the faster of the two numpy versions (``numpy_variant``: "same formula" or
    "textbook"), so ``speedup`` is against the best plain numpy; ``max_rel_diff`` compares the kernel
    with the numpy version of the same formula (max |f - f_ref| / max |f_ref|).
    """
    rows = []
    for size in sizes:
        load_before = os.getloadavg()[0]
        x, u, bonds, coef = lattice_bonds(size)
        idx32 = bonds.indices.astype(np.int32)
        f = np.zeros_like(x)
        w = np.zeros(len(x))
        kernel = pmb_kernel(2, False)  # the compiled variant the solvers run (no breaking)
        args_nb = (x, u, bonds.indptr, idx32, coef, f, w, NO_FLAGS, NO_FLAGS, 0.0)
        kernel(*args_nb)  # compile / warm up
        t_nb = _best(kernel, args_nb, repeats)
        owner = bonds.owner
        args = (x, u, owner, bonds.indices, bonds.length, coef)
        ref = numpy_pmb_forces(*args)
        t_same = _best(numpy_pmb_forces, args, max(1, repeats // 2))
        t_text = _best(numpy_textbook_forces, args, max(1, repeats // 2))
        t_np = min(t_same, t_text)
        nb = bonds.n_bonds
        rows.append({"bonds": nb, "particles": len(x), "numba_s": t_nb, "numpy_s": t_np,
                     "numba_updates_per_s": nb / t_nb, "numpy_updates_per_s": nb / t_np, "speedup": t_np / t_nb,
                     "numpy_variant": "textbook" if t_text <= t_same else "same formula",
                     "numpy_same_formula_s": t_same, "numpy_textbook_s": t_text,
                     "max_rel_diff": float(np.max(np.abs(f - ref)) / np.max(np.abs(ref))),
                     "threads": int(numba.get_num_threads()), "load_before": load_before,
                     "load_after": os.getloadavg()[0]})
    return rows


def format_bench(rows: list[dict]) -> str:
    """A text table of ``bench_bonds`` rows (the load columns when the rows have them)."""
    lines = [f"{'bonds':>10} {'particles':>10} {'numba upd/s':>12} {'numpy upd/s':>12} {'speedup':>8} "
             f"{'max diff':>9} {'threads':>7} {'load':>11}"]
    for r in rows:
        load = f"{r['load_before']:.2f}/{r['load_after']:.2f}" if "load_before" in r else "-"
        lines.append(f"{r['bonds']:>10d} {r['particles']:>10d} {r['numba_updates_per_s']:>12.3e} "
                     f"{r['numpy_updates_per_s']:>12.3e} {r['speedup']:>8.1f} {r.get('max_rel_diff', 0.0):>9.1e} "
                     f"{r.get('threads', 0):>7d} {load:>11}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sizes = [float(a) for a in sys.argv[1:]] or [1e5, 1e6, 1e7]
    print(format_bench(bench_bonds(sizes)))
