"""The paper's scenarios as layered parameter files: everything a family or a case means
is in its file (``force_feedback`` included), so a scenario name means the same to the
runner, the stability report, the in-process API and the tests."""

from __future__ import annotations

from .resources import config_path

FAMILIES = ("paper", "recommended")
CASES = {
    "case1": ("case1.yaml",),
    "case2": ("case2.yaml",),
    "impact": ("case1.yaml", "impact.yaml"),
}


def scenario_files(family: str, case: str) -> list[str]:
    """The parameter files of ``family`` x ``case`` in the order they are layered."""
    if family not in FAMILIES:
        raise ValueError(f"family = {family!r}: must be one of {list(FAMILIES)}")
    if case not in CASES:
        raise ValueError(f"case = {case!r}: must be one of {list(CASES)}")
    return [config_path(name) for name in ("common.yaml", f"{family}.yaml", *CASES[case])]


def parse_scenario(name: str) -> tuple[str, str]:
    """'recommended/case1' -> ('recommended', 'case1'), validated."""
    family, _, case = name.partition("/")
    scenario_files(family, case)
    return family, case
