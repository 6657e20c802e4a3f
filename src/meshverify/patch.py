"""Patch tests: the linear (and quadratic) patch test over methods, integrations and node sets.

Each row is one ``meshverify run`` of the problem ``patch_linear`` (or ``patch_quadratic``), so
the patch suite and a user's own patch scene give the same numbers. A row passes when both the
relative L2 error and the relative max error are below ``tol`` (1e-10).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .run import run_scene
from .scene import scene_from_dict

__all__ = ["patch_cases", "run_patch_suite", "format_rows", "PASS_TOL"]

PASS_TOL = 1e-10


def patch_cases(quadratic: bool = True, gauss_orders: Iterable[int] = range(1, 7)) -> list[dict[str, Any]]:
    """The [method] tables of the suite, with the problem each one is tested on."""
    cases: list[dict[str, Any]] = []
    for problem, basis, element in (("patch_linear", 1, "P1"), ("patch_quadratic", 2, "P2")):
        if problem == "patch_quadratic" and not quadratic:
            continue
        cases.append({"problem": problem, "method": {"name": "fem", "element": element}})
        for order in gauss_orders:
            for offset in (0.0, 0.5):
                cases.append({"problem": problem, "method": {
                    "name": "rkpm", "basis": basis, "support": basis + 1.0, "integration": "gauss",
                    "order": order, "offset": offset}})
        for integration in ("dni", "scni"):
            cases.append({"problem": problem, "method": {
                "name": "rkpm", "basis": basis, "support": basis + 1.0, "integration": integration}})
    return cases


def _row(case: dict[str, Any], nodes: dict[str, Any], record: dict[str, Any], tol: float) -> dict[str, Any]:
    m = case["method"]
    if m["name"] == "fem":
        integration, order = m["element"], int(m["element"][1])
    else:
        integration = m["integration"]
        order = m.get("order") if integration == "gauss" else None
    err = record["errors"]
    l2 = err.get("l2", float("nan"))
    mx = err.get("max_rel", float("nan"))
    return {
        "problem": case["problem"],
        "method": m["name"],
        "integration": integration,
        "order": order,
        "cells": ("misaligned" if m.get("offset") else "aligned") if m.get("integration") == "gauss" else None,
        "basis": m.get("basis"),
        "nodes": nodes["kind"] if nodes["kind"] != "file" else f"file:{nodes['file']}",
        "n_nodes": record["n_nodes"],
        "max_error": mx,
        "l2_error": l2,
        "passed": bool(record["status"] == "ok" and l2 < tol and mx < tol),
        "status": record["status"],
        "error": record.get("error"),
    }


def run_patch_suite(
    node_sets: Iterable[dict[str, Any]],
    cases: list[dict[str, Any]] | None = None,
    material: dict[str, Any] | None = None,
    tol: float = PASS_TOL,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every case on every node set (a [nodes] table each); one row per run."""
    cases = cases if cases is not None else patch_cases()
    node_sets = list(node_sets)
    rows = []
    total = len(cases) * len(node_sets)
    for nodes in node_sets:
        for case in cases:
            scene = {
                "name": f"patch-{case['problem']}",
                "problem": {"name": case["problem"]},
                "nodes": dict(nodes),
                "method": dict(case["method"]),
                "outputs": {"norms": ["l2", "max_abs"], "vtu": False},
            }
            if material:
                scene["material"] = dict(material)
            record = run_scene(scene_from_dict(scene))
            if record["status"] == "ok":
                record["errors"]["max_rel"] = record["errors"]["max_abs"] / _max_exact(scene)
            rows.append(_row(case, nodes, record, tol))
            if progress:
                progress(len(rows), total)
    return rows


def _max_exact(scene: dict[str, Any]) -> float:
    problem = scene_from_dict(scene).build_problem()
    x, _ = problem.domain.quadrature(problem.domain.min_extent / 8)
    return float(np.max(np.linalg.norm(problem.exact_u(x), axis=1)))


def format_rows(rows: list[dict[str, Any]]) -> str:
    head = f"{'problem':16s} {'method':6s} {'integration':11s} {'order':>5s} {'cells':10s} {'nodes':10s} " \
           f"{'max error':>10s} {'L2 error':>10s}  result"
    lines = [head, "-" * len(head)]
    for r in rows:
        res = "PASS" if r["passed"] else ("FAIL" if r["status"] == "ok" else f"ERROR: {r['error']}")
        lines.append(
            f"{r['problem']:16s} {r['method']:6s} {r['integration']:11s} {str(r['order'] or '-'):>5s} "
            f"{(r['cells'] or '-'):10s} {r['nodes'][:10]:10s} {r['max_error']:10.2e} {r['l2_error']:10.2e}  {res}"
        )
    return "\n".join(lines)
