"""Environment: where and how the study ran, and the code that computed its runs."""

from __future__ import annotations

from ..context import ReportContext
from ..tables import value
from . import register_section


def render(ctx: ReportContext) -> None:
    """Where and how the study ran (from study.json) and the versions and code fingerprints in the results."""
    doc, study = ctx.doc, ctx.study
    doc.heading("Environment")
    env = study.get("environment") or {}
    rows = [["created", value(study.get("created"))], ["python", value(env.get("python"))],
            ["machine", value(env.get("machine"))]]
    if "cpus" in env:
        rows.append(["cpus", value(env.get("cpus"))])
    if "version" in ctx.df.columns:
        rows.append(["meshverify version(s) in results",
                     ", ".join(str(v) for v in dict.fromkeys(ctx.df["version"].dropna().tolist())) or "-"])
    if "code" in ctx.df.columns:
        codes = list(dict.fromkeys(ctx.df["code"].dropna().tolist()))
        rows.append(["code fingerprint(s) of the runs (`meshverify report --check` compares them with the "
                     "installed code)", ", ".join(str(c) for c in codes) or "-"])
    doc.table(["item", "value"], rows)
    if study.get("command"):
        doc.para("Command line:")
        doc.code(str(study["command"]))
    packages = env.get("packages") or {}
    if packages:
        doc.table(["package", "version"], [[str(k), str(v)] for k, v in sorted(packages.items())])
    elif study:
        doc.para("study.json lists no package versions.")


register_section("environment", render, kinds=None, order=100)
