"""Final state: each label's finest explicit run at its end time, and the deformed outline."""

from __future__ import annotations

import json

from .. import figures as figs
from ..analysis import finest_rows
from ..context import ReportContext
from . import register_section


def render(ctx: ReportContext) -> None:
    """Each curve's finest run in its final state, side by side, coloured by the field that matters
    (equivalent plastic strain, else von Mises stress, else |u|), and the deformed outline (largest
    first coordinate per height), read from each run's fields.vtu. Absent when no run wrote one or
    the runs are static."""
    ok = ctx.ok
    if ok.empty or "run_id" not in ok.columns or not (ctx.out / "runs").is_dir():
        return
    fin = finest_rows(ok)
    states = {}
    for i in fin.index:
        path = ctx.out / "runs" / str(fin.loc[i, "run_id"]) / "fields.vtu"
        record = ctx.out / "runs" / str(fin.loc[i, "run_id"]) / "result.json"
        if not path.is_file() or not record.is_file() or "dynamics" not in json.loads(record.read_text()):
            continue
        import meshio

        mesh = meshio.read(path)
        states[str(fin.loc[i, "curve"])] = (mesh.points[:, :2], mesh.point_data)
    if not states:
        return
    ctx.doc.heading("Final state")
    path = figs.final_state_figure(states, ctx.figdir / "final_state.png")
    ctx.figure(path, "each label's finest run at the end time: nodes or particles at X + u, coloured by the "
                     "equivalent plastic strain (else von Mises stress, else |u|); right: the deformed outline, "
                     "the largest first coordinate (x or r) in each height band")


register_section("final_state", render, kinds=("run",), order=70)
