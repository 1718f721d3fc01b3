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


#: sensor profiles, ``config/sensor_<name>.yaml``, layered last
SENSOR_PROFILES = ("ideal", "realistic")


def scenario_files(family: str, case: str, sensor: str = "ideal") -> list[str]:
    """The parameter files of one scenario, in the order they are layered.

    Parameters
    ----------
    family : {"paper", "recommended"}
        The law: as printed, or with the remedies.
    case : {"case1", "case2", "impact"}
        Table III, Table IV, or case 1 with the target faster than planned (Fig. 7).
    sensor : {"ideal", "realistic"}
        The sensor profile, layered last.

    Returns
    -------
    list of str
        Paths: ``common.yaml``, the family, the case (and ``impact.yaml``), the profile.

    Raises
    ------
    ValueError
        For an unknown family, case or profile, naming the choices.
    """
    if family not in FAMILIES:
        raise ValueError(f"family = {family!r}: must be one of {list(FAMILIES)}")
    if case not in CASES:
        raise ValueError(f"case = {case!r}: must be one of {list(CASES)}")
    if sensor not in SENSOR_PROFILES:
        raise ValueError(f"sensor = {sensor!r}: must be one of {list(SENSOR_PROFILES)}")
    names = ("common.yaml", f"{family}.yaml", *CASES[case], f"sensor_{sensor}.yaml")
    return [config_path(name) for name in names]


def parse_scenario(name: str) -> tuple[str, str]:
    """'recommended/case1' -> ('recommended', 'case1'), validated."""
    family, _, case = name.partition("/")
    scenario_files(family, case)
    return family, case
