"""``meshverify stability``: hard cases for every method, each run judged PASS, DIAGNOSED,
DEGRADED or FAIL (``verdict``), run through the study machinery (``suite``), reported with a
matrix and a figure per case (``report``). A case is one module in ``stability/cases/`` ending
with one ``register_case(Case(...))`` line (``registry``).
"""

from .registry import Case, CaseRun, Judgement, Outcome, available_cases, get_case, register_case
from .suite import run_suite
from .verdict import VERDICTS, classify, screen

__all__ = ["Case", "CaseRun", "Judgement", "Outcome", "available_cases", "get_case", "register_case", "run_suite",
           "VERDICTS", "classify", "screen"]
