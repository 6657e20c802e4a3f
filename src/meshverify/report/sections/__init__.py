"""Sections of the study report, found through one registry.

A section is one module that ends with one registration line::

    register_section("convergence", render, kinds=("run",), order=10)

``render(ctx)`` (a :class:`~meshverify.report.context.ReportContext`) writes the section into
``ctx.doc`` and returns early, writing nothing or a note, when the study lacks what it needs;
``kinds``: the study kinds it serves (None: every kind); ``order``: where it stands among the
sections of a kind (ascending; equal orders keep the order of registration). ``render_report``
renders ``sections_for(kind)`` of the study's kind, each guarded so that an error becomes a note.
The builtin sections are the modules of ``_BUILTIN``; a section outside the package only needs the
``register_section`` call, run before the report is rendered.

Every kind's report opens with the summary (order 0) and closes with the failed runs (90) and the
environment (100); the sections of a kind stand between (kind run: 10 convergence to 80 damage maps,
each module's last line says its order).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import import_module

from ..context import ReportContext

__all__ = ["Section", "SECTIONS", "register_section", "unregister_section", "sections_for", "study_kinds"]


@dataclass(frozen=True)
class Section:
    """A registered section: ``render(ctx)`` in the reports of ``kinds`` at ``order``."""

    name: str
    render: Callable[[ReportContext], None]
    kinds: frozenset[str] | None  # None: every kind
    order: int

    def serves(self, kind: str) -> bool:
        """Whether the section is part of a report of study kind ``kind``."""
        return self.kinds is None or kind in self.kinds


SECTIONS: dict[str, Section] = {}
#: the sections that ship with meshverify; each module registers itself on import
_BUILTIN = ("summary", "convergence", "cost", "time_to_reach", "time_and_memory", "time_per_phase", "quantities",
            "against_fem", "richardson", "histories", "final_state", "damage_maps", "patch", "modes", "failures",
            "environment")


def register_section(name: str, render: Callable[[ReportContext], None], *, kinds: Iterable[str] | None,
                     order: int) -> Section:
    """Show ``render`` in the reports of the study ``kinds`` (None: every kind) at ``order``; a second
    registration under ``name`` replaces the first. Returns the registered Section."""
    section = Section(name, render, None if kinds is None else frozenset(kinds), int(order))
    SECTIONS[name] = section
    return section


def unregister_section(name: str) -> Section | None:
    """Take the section ``name`` out of every report. Returns it (None if none was registered)."""
    return SECTIONS.pop(name, None)


def _sections() -> list[Section]:
    """Every registered section by order, the builtin ones loaded first (ties: registration order)."""
    for module in _BUILTIN:
        import_module(f"{__name__}.{module}")
    return sorted(SECTIONS.values(), key=lambda s: s.order)


def sections_for(kind: str) -> list[Section]:
    """The sections of a report of study kind ``kind``, in the order they are rendered."""
    return [s for s in _sections() if s.serves(kind)]


def study_kinds() -> list[str]:
    """The study kinds some section serves by name, in the order of their first section."""
    return list(dict.fromkeys(k for s in _sections() if s.kinds is not None for k in sorted(s.kinds)))
