"""The README a newcomer reads first: a quick start on its first screen whose commands parse,
the set-up's test command the one CI runs, links that lead somewhere, none of the project's
own bookkeeping words."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from hevhil.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
DOCS = sorted((ROOT / "docs").glob("*.md"))
FIRST_SCREEN = 30


def blocks(text: str) -> list[str]:
    """The indented command lines of a Markdown text, their comments cut."""
    return [line.strip().split("  #")[0].strip() for line in text.splitlines()
            if line.startswith("    ") and line.strip() and not line.strip().startswith(("|", "-"))]


def slug(title: str) -> str:
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def test_the_quick_start_is_the_first_screen_and_its_commands_parse() -> None:
    head = README.splitlines()[:FIRST_SCREEN]
    assert "## Quick start" in head
    commands = [c for c in blocks("\n".join(head)) if c.startswith("hevhil ")]
    assert {c.split()[1] for c in commands} >= {"simulate", "run", "monitor", "dump"}
    assert "pip install -e '.[all]'" in "\n".join(head)
    for command in commands:
        build_parser().parse_args(shlex.split(command)[1:])  # exits 2 on a bad flag
    watch = [c for c in commands if c.split()[1] in ("monitor", "dump")]
    assert all("--duration" in c or "--count" in c for c in watch)  # bounded output


def test_the_readmes_test_command_is_the_one_ci_runs() -> None:
    setup = README.split("## Set-up: two commands", 1)[1].split("\n## ", 1)[0]
    tests = next(c for c in blocks(setup) if "pytest" in c)
    install, command = (part.strip() for part in tests.split("&&"))
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert f".ci/host-only {command}\n" in ci
    extras = set(re.search(r"\[(.+)\]", install).group(1).split(","))
    ci_extras = set(re.search(r"-e '\.\[(.+)\]'", ci).group(1).split(","))
    assert extras <= ci_extras
    main_job = next(c for c in blocks(setup) if c.endswith("hevhil run"))
    assert "[all]" in main_job


@pytest.mark.parametrize("path", [ROOT / "README.md", *DOCS], ids=lambda p: p.name)
def test_every_relative_link_leads_to_a_file_and_heading(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue
        file, _, anchor = target.partition("#")
        linked = (path.parent / file).resolve() if file else path
        assert linked.exists(), f"{path.name}: {target}"
        if anchor and linked.suffix == ".md":
            headings = re.findall(r"(?m)^#+ (.+)$", linked.read_text(encoding="utf-8"))
            assert anchor in {slug(h) for h in headings}, f"{path.name}: {target}"


@pytest.mark.parametrize("path", [ROOT / "README.md", *DOCS], ids=lambda p: p.name)
def test_no_bookkeeping_words(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    # the paper is "the paper"; words of the project's own bookkeeping stay out of its docs
    found = re.findall(r"\bissue\s+\d+|\bprevious\s+session\b|\bthe\s+seed\b|\bthe\s+issue\b",
                       text)
    assert found == []
