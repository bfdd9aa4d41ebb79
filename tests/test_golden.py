"""Every built-in case against the numbers frozen in tests/golden/reproduce.json.

The golden file was written from the code before the simulation-kernel refactor; a refactor
that changes no behaviour reproduces every metric and trajectory sample to relative 1e-9.
Regenerate deliberately (after an intended change) with ``python tests/golden/make_golden.py``.
"""

import json

import pytest

from golden.golden_cases import GOLDEN_PATH, REGENERATE, case_names, compare, run_case


def _golden() -> dict[str, dict]:
    if not GOLDEN_PATH.exists():
        raise FileNotFoundError(f"{GOLDEN_PATH} is missing; write it with `{REGENERATE}`")
    return {rec["case"]: rec for rec in json.loads(GOLDEN_PATH.read_text())["cases"]}


GOLDEN = _golden()


def test_golden_file_covers_every_built_in_case():
    assert list(GOLDEN) == case_names()


@pytest.mark.parametrize("name", case_names())
def test_case_matches_golden_numbers(name):
    assert name in GOLDEN, f"{name} has no golden numbers; regenerate with `{REGENERATE}`"
    actual = json.loads(json.dumps(run_case(name), allow_nan=False))  # as the file stores it
    differences = compare(actual, GOLDEN[name], where=name)
    assert not differences, "\n".join(differences[:20])
