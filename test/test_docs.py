"""The docs as tests: the links and section references resolve, the generated pages are the
code's, the README's topic table and commands are the code's, every test the reliability page
names exists, and nothing narrates the project's history."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from helpers import REPO

ROOT = Path(REPO)
PAGES = sorted(
    [
        ROOT / "README.md",
        ROOT / "CONTRIBUTING.md",
        ROOT / "CHANGELOG.md",
        ROOT / "bench" / "probes" / "README.md",
        *(ROOT / "docs").glob("*.md"),
    ]
)
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
#: development-diary wording: the docs and comments describe the software as it is now
DIARY = re.compile(
    r"session \d+|this session|the session (before|after)|an hour (before|later)|quarter-hour"
    r"|(slow|quiet|noisy)(er)? (hour|minute|spell)|\bround ?\d\b|round-\d|issue \d+"
    r"|clean clone|crashed once|mainjob\d|so I |\bI (took|tried|measured)\b",
    re.IGNORECASE,
)


def _slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = heading.strip().lower().replace("`", "")
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {_slug(line.lstrip("#")) for line in text.splitlines() if line.startswith("#")}


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return [a or b for a, b in LINK.findall(text)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_internal_link_and_section_reference_resolves(page):
    broken = []
    for link in _links(page):
        if re.match(r"[a-z]+://", link) or link.startswith("mailto:"):
            continue
        path, _, anchor = link.partition("#")
        target = (page.parent / path).resolve() if path else page
        if not target.exists():
            broken.append(f"{link}: no file {target.relative_to(ROOT)}")
        elif anchor and target.suffix == ".md" and anchor not in _anchors(target):
            broken.append(f"{link}: no section '{anchor}' in {target.relative_to(ROOT)}")
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


def test_the_readme_is_a_front_door_that_links_every_docs_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 300
    linked = {link.partition("#")[0] for link in _links(ROOT / "README.md")}
    for page in (ROOT / "docs").glob("*.md"):
        assert f"docs/{page.name}" in linked, f"README does not link docs/{page.name}"


def test_the_generated_pages_are_what_the_code_writes():
    """docs/parameters.md from the parameter tables, docs/performance.md from the benches'
    result files: run ``python -m space_robot_impedance.tools.docs_pages`` when this fails."""
    from space_robot_impedance.tools.docs_pages import pages

    for path, text in pages(ROOT).items():
        assert path.read_text() == text, f"{path.relative_to(ROOT)} is stale"


def test_the_parameter_page_lists_every_parameter_with_its_default():
    from space_robot_impedance.params.controller import CONTROLLER_PARAMETERS
    from space_robot_impedance.params.recorder import RECORDER_PARAMETERS
    from space_robot_impedance.params.sim import SIM_PARAMETERS

    page = (ROOT / "docs" / "parameters.md").read_text()
    for spec in (*SIM_PARAMETERS, *CONTROLLER_PARAMETERS, *RECORDER_PARAMETERS):
        assert f"| `{spec.name}` |" in page and spec.description in page, spec.name


def test_the_readme_topic_table_is_the_graph():
    """Every topic the package publishes or takes, with its message type, and no other."""
    from space_robot_impedance import topics

    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Topics") : readme.index("\n## ", readme.index("## Topics"))]
    rows = re.findall(r"^\| `(/[^`]+)` \| `([^`]+)` \|", section, re.M)
    expected = {
        topic.name: topic.type
        for topic in (*topics.RECORDED_TOPICS, topics.TF, topics.DIAGNOSTICS)
    }
    assert dict(rows) == expected
    assert len(rows) == len(expected), "a topic is listed twice"


def test_the_readme_commands_are_the_packages():
    """The executables, parameter files and make targets the README tells a user to run."""
    readme = (ROOT / "README.md").read_text()
    setup = (ROOT / "setup.py").read_text()
    executables = set(re.findall(r'"(\w+) = [\w.]+:\w+"', setup))
    named = set(re.findall(r"\.venv/bin/(\w+)", readme))
    named |= set(re.findall(r"ros2 run space_robot_impedance (\w+)", readme))
    assert named and named <= executables, named - executables
    for name in re.findall(r"config/([\w.]+\.(?:yaml|urdf|xml))", readme):
        assert (ROOT / "config" / name).exists(), name
    makefile = (ROOT / "Makefile").read_text()
    for target in re.findall(r"^make (\w+)", readme, re.M):
        assert re.search(rf"^{target}:", makefile, re.M), f"no make target {target}"
    assert "make test" in (ROOT / ".ci" / "run").read_text()
    (launch,) = set(re.findall(r"ros2 launch space_robot_impedance ([\w.]+)", readme))
    assert (ROOT / "launch" / launch).exists()


def _test_functions(module: Path) -> set[str]:
    tree = ast.parse(module.read_text())
    return {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}


def test_every_test_the_reliability_page_names_exists():
    page = (ROOT / "docs" / "reliability.md").read_text()
    named = re.findall(r"`(test_\w+\.py)::(test_\w+)`", page)
    assert len(named) > 20
    missing = [
        f"{module}::{name}"
        for module, name in named
        if name not in _test_functions(ROOT / "test" / module)
    ]
    assert not missing, missing


def _diary(text: str) -> list[str]:
    return [match.group(0) for match in DIARY.finditer(text)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_docs_describe_the_software_not_its_history(page):
    found = _diary(page.read_text())
    assert not found, f"{page.relative_to(ROOT)} narrates the history: {found}"


def test_the_code_comments_describe_the_software_not_its_history():
    sources = [
        p
        for folder in ("space_robot_impedance", "sim_node", "test", "bench", "launch")
        for p in (ROOT / folder).rglob("*.py")
        if p.name != "test_docs.py"
    ]
    found = {str(p.relative_to(ROOT)): hits for p in sources if (hits := _diary(p.read_text()))}
    assert not found, f"development-diary wording: {found}"


def test_the_diary_check_catches_what_it_is_for():
    for text in (
        "measured in session 17",
        "an hour before",
        "in a noisy quarter-hour",
        "round 1's remedy",
        "issue 11",
        "the clean clone took 300 s",
    ):
        assert _diary(text), text
    assert not _diary("each node's per-period rules; the sessions share them")
