"""Reports: figures and tables built from results that runs wrote; nothing here solves."""

from .analysis import fit_slope, pareto_front, time_to_reach
from .modes import plot_mode
from .render import render_report

__all__ = ["render_report", "fit_slope", "time_to_reach", "pareto_front", "plot_mode"]
