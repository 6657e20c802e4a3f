"""Reports: figures and tables built from results that runs wrote; nothing here solves.

A report is the sections registered for the study's kind (``sections``: one module each, ending
in ``register_section(...)``), rendered in order into one ``ReportContext``.
"""

from .analysis import fit_slope, pareto_front, richardson, time_to_reach
from .context import ReportContext
from .modes import plot_mode
from .render import render_report
from .sections import register_section, sections_for, unregister_section

__all__ = ["render_report", "ReportContext", "register_section", "unregister_section", "sections_for", "fit_slope",
           "time_to_reach", "pareto_front", "richardson", "plot_mode"]
