"""meshverify.testing (issue 16, item 3): the assertions pass where the method is right and fail,
with the numbers, where it is not."""

from __future__ import annotations

import pytest

from meshverify.studies import run_study, study_from_dict
from meshverify.testing import assert_patch, assert_rates


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    study = study_from_dict({"name": "r", "base": {"problem": {"name": "poisson_sine"}, "outputs": {"vtu": False}},
                             "sweep": {"methods": [{"name": "fem", "element": "P1"}],
                                       "product": {"nodes.spacing": [0.25, 0.125, 0.0625, 0.03125]}}})
    return run_study(study, tmp_path_factory.mktemp("r"), progress=False)


def test_assert_rates_accepts_the_theoretical_rate(results):
    assert abs(assert_rates(results, "fem-P1", "l2", expected=2.0, tol=0.1) - 2.0) < 0.1
    assert abs(assert_rates(results["table"], "fem-P1", "h1", expected=1.0, tol=0.1) - 1.0) < 0.1


def test_assert_rates_fails_with_the_numbers(results):
    with pytest.raises(AssertionError, match=r"fem-P1 l2 rate 1\.9\d\d on the 3 finest levels .* expected 3 \+- 0\.1"):
        assert_rates(results, "fem-P1", "l2", expected=3.0, tol=0.1)
    with pytest.raises(AssertionError, match="no curve 'rkpm-scni'"):
        assert_rates(results, "rkpm-scni", "l2", expected=2.0)


def test_assert_patch_passes_scni_and_fails_dni():
    rows = assert_patch({"name": "rkpm", "integration": "scni"}, nodes=("grid", "perturbed"), spacing=0.25)
    assert len(rows) == 2 and max(r["max_error"] for r in rows) < 1e-8
    with pytest.raises(AssertionError, match=r"patch_linear on grid: l2 1\.\d+e-03"):
        assert_patch({"name": "rkpm", "integration": "dni"}, nodes=("grid",), spacing=0.25)


@pytest.mark.slow
def test_the_readme_example_of_the_helpers_runs(tmp_path, monkeypatch):
    import re
    from pathlib import Path

    root = Path(__file__).parent.parent
    text = (root / "README.md").read_text()
    block = re.search(r"\*\*In your own tests\.\*\*.*?```python\n(.*?)```", text, re.S)
    assert block, "README has the meshverify.testing example"
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)  # noqa: S102 - the README's own example
    monkeypatch.chdir(root)
    namespace["test_scni_converges_and_passes_the_patch_test"](tmp_path)
