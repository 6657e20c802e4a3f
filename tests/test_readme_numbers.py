"""Every result number of README.md against the one field its pointer names (issue 23, item 4).

The pointers, the check and the rewrite are ``studies/readme_figures.py`` (its docstring has the
syntax, what counts as a result-looking number and what is exempt). Here: the shipped README agrees
with the shipped reports, and a scratch copy with a wrong integer, a wrong end of a range, a wrong
2-decimal figure, a wrong percentage, an unpointed result or a pointer that finds nothing fails. The
mutations are chosen from the README's own pointers, so these tests hold after the reports are
regenerated and the README rewritten from them."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).parent.parent
_spec = importlib.util.spec_from_file_location("readme_figures", ROOT / "studies" / "readme_figures.py")
rf = importlib.util.module_from_spec(_spec)
sys.modules["readme_figures"] = rf
_spec.loader.exec_module(rf)

README = ROOT / "README.md"


def _pointed(pred):
    """The first pointed number of the shipped README whose (token, pointer text) satisfies pred."""
    binds, *_ = rf.bindings(README.read_text())
    for b in binds:
        if b.token is not None and not b.pointer.none and pred(b.token, b.pointer.describe()):
            return b
    raise AssertionError("no such pointed number in README.md")


def _scratch(tmp_path: Path, part, new: str) -> Path:
    text = README.read_text()
    copy = tmp_path / "README.md"
    copy.write_text(text[:part.start] + new + text[part.end:])
    return copy


def _decimals(part) -> int:
    return part.style[0] if not part.style[1] else -1


def test_the_shipped_readme_agrees_with_the_shipped_reports():
    res = rf.check(README)
    assert not res.errors, "\n".join(res.errors)
    assert sum(1 for b, _ in res.checked if b.token is not None) >= 100  # the tables and the prose are pointed


def test_a_wrong_integer_fails(tmp_path):
    """The drift of issue 23: DNI's largest factor on irregular nodes printed 654 where the field is 611."""
    b = _pointed(lambda t, p: "case=irregular_*" in p and "rkpm-dni" in p and _decimals(t.parts[0]) == 0)
    wrong = str(int(b.token.parts[0].text) + 43)
    res = rf.check(_scratch(tmp_path, b.token.parts[0], wrong))
    assert any(f":{b.line}: printed {wrong}, field" in e for e in res.errors), res.errors
    # a count, compared exactly
    c = _pointed(lambda t, p: "agg=count" in p and "verdict=PASS" in p)
    res = rf.check(_scratch(tmp_path, c.token.parts[0], str(int(c.token.parts[0].text) + 1)))
    assert any("agg=count" in e and "printed" in e for e in res.errors), res.errors


@pytest.mark.parametrize("end", [0, 1])
def test_a_wrong_end_of_a_range_fails(tmp_path, end):
    b = _pointed(lambda t, p: t.is_range and _decimals(t.parts[0]) == 0 and "per=label" in p)
    part = b.token.parts[end]
    wrong = str(int(part.text) + (1 if end else -1))
    res = rf.check(_scratch(tmp_path, part, wrong))
    which = "high" if end else "low"
    assert any(f"printed {wrong} ({which} end of" in e for e in res.errors), res.errors


def test_a_wrong_two_decimal_figure_fails(tmp_path):
    # a field of a results.parquet (exact): any change past half a unit fails
    b = _pointed(lambda t, p: not t.is_range and _decimals(t.parts[0]) == 2 and ".parquet" in p and "agg" not in p)
    wrong = f"{float(b.token.parts[0].text) + 0.03:.2f}"
    res = rf.check(_scratch(tmp_path, b.token.parts[0], wrong))
    assert any(f"printed {wrong}" in e for e in res.errors), res.errors
    # a cell of a report printed to the same two decimals: one unit off fails
    b = _pointed(lambda t, p: _decimals(t.parts[0]) == 2 and "report.md" in p and "x fastest" in p)
    wrong = f"{float(b.token.parts[0].text) + 0.01:.2f}"
    res = rf.check(_scratch(tmp_path, b.token.parts[0], wrong))
    assert any(f"printed {wrong}, field" in e for e in res.errors), res.errors


def test_a_wrong_percentage_fails(tmp_path):
    b = _pointed(lambda t, p: t.percent and _decimals(t.parts[0]) == 2 and "absmax" in p)
    wrong = f"{float(b.token.parts[0].text) + 0.02:.2f}"
    res = rf.check(_scratch(tmp_path, b.token.parts[0], wrong))
    assert any(f"printed {wrong} %" in e for e in res.errors), res.errors


def test_a_result_without_a_pointer_fails(tmp_path):
    copy = tmp_path / "README.md"
    copy.write_text(README.read_text() + "\nThe new scheme is 3.7 times faster and reaches 1e-5.\n")
    res = rf.check(copy)
    assert sum("result-looking number without a pointer" in e for e in res.errors) == 2, res.errors


def test_a_pointer_that_finds_nothing_is_an_error_and_write_writes_nothing(tmp_path):
    text = README.read_text()
    assert "row RKPM DNI: label=rkpm-dni\n" in text
    copy = tmp_path / "README.md"
    copy.write_text(text.replace("row RKPM DNI: label=rkpm-dni\n", "row RKPM DNI: label=rkpm-dnx\n"))
    res = rf.write(copy)
    assert any("no row matches" in e and "label=rkpm-dnx" in e for e in res.errors), res.errors
    assert copy.read_text() == text.replace("label=rkpm-dni\n", "label=rkpm-dnx\n")  # untouched
    # --partial: what resolves is rewritten, the broken pointer stays reported
    c = _pointed(lambda t, p: "agg=count" in p and "verdict=PASS" in p)
    right = c.token.parts[0].text
    broken = text.replace("row RKPM DNI: label=rkpm-dni\n", "row RKPM DNI: label=rkpm-dnx\n")
    assert c.token.end < text.index("row RKPM DNI")  # the mutation does not move the broken pointer
    copy.write_text(broken[:c.token.parts[0].start] + str(int(right) + 5) + broken[c.token.parts[0].end:])
    res = rf.write(copy, partial=True)
    assert copy.read_text() == broken and any("label=rkpm-dnx" in e for e in res.errors)
    copy.write_text(text.replace("&col=t_solution to 1.00e-03 [s] -->", "&col=t_solution to 1e-3 [s] -->", 1))
    res = rf.check(copy)
    assert any("no column 't_solution to 1e-3 [s]'" in e for e in res.errors), res.errors


def test_write_refreshes_the_readme_from_regenerated_reports(tmp_path):
    """What `--write` does after a regeneration: every pointed number follows its field, in the
    README's own format; afterwards the check passes against the new reports."""
    root = tmp_path / "repo"
    (root / "reports" / "hard_cases").mkdir(parents=True)
    for d in (ROOT / "reports").iterdir():
        if d.name != "hard_cases":
            (root / "reports" / d.name).symlink_to(d)
    for f in (ROOT / "reports" / "hard_cases").iterdir():
        if f.name != "results.parquet":
            (root / "reports" / "hard_cases" / f.name).symlink_to(f)
    df = pd.read_parquet(ROOT / "reports" / "hard_cases" / "results.parquet")
    df["value"] = df["value"] * 1.1
    df.to_parquet(root / "reports" / "hard_cases" / "results.parquet")
    copy = tmp_path / "README.md"
    copy.write_text(README.read_text())
    b = _pointed(lambda t, p: "case=irregular_*" in p and "rkpm-dni" in p)
    old = rf.resolve(b.pointer, rf.Sources(ROOT)).values[0][0]
    assert not rf.check(copy, root).blocking
    assert rf.main(["--write", "--readme", str(copy), "--root", str(root)]) == 0
    after = copy.read_text()
    assert after != README.read_text()
    shift = len(f"{old * 1.1:.0f}") - len(b.token.parts[0].text)
    assert after[b.token.parts[0].start:b.token.parts[0].end + shift] == f"{old * 1.1:.0f}"
    assert not rf.check(copy, root).errors


def test_the_command_line_reports_the_line_the_printed_value_and_the_field(tmp_path):
    b = _pointed(lambda t, p: "case=irregular_*" in p and "rkpm-dni" in p)
    copy = _scratch(tmp_path, b.token.parts[0], "654")
    out = subprocess.run([sys.executable, str(ROOT / "studies" / "readme_figures.py"), "--check", "--readme",
                          str(copy)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1
    assert f"README.md:{b.line}: printed 654, field " in out.stdout, out.stdout
    assert "nothing was written" not in out.stdout


def test_the_scanner_finds_results_and_leaves_names_and_formulas():
    text = "P1 Q2 o4 1D 63k-dof 1/2 g t^2 v0.1.0 `run --jobs 2` | 5-15 | 1.0 to 2.2 | -2.0 % | 1.01x | 1.5e-7 | 611"
    toks = rf.tokens(text, rf.masked(text))
    assert [t.text for t in toks] == ["5-15", "1.0 to 2.2", "-2.0 %", "1.01x", "1.5e-7", "611"]
    assert toks[0].is_range and toks[1].is_range and toks[2].percent
    p = rf.Part(0, 0, "1.5e-7")
    assert p.format(1.234e-8) == "1.2e-8" and rf.Part(0, 0, "5.88e-02").format(0.1234) == "1.23e-01"
    assert rf.Part(0, 0, "+0.51").format(-0.2) == "-0.20" and rf.Part(0, 0, "611").format(653.6) == "654"
    assert rf.agrees(2.2, 0.05, 2.15, 0.005) and not rf.agrees(26.78, 0.005, 26.77, 0.005)
    assert rf.agrees(2.42, 0.005, 2.415) and not rf.agrees(654, 0.5, 610.745)
