"""The `hevhil` command: one module per command under hevhil.tools, each listed by cli.TOOLS; a
command whose module cannot be imported (an optional dependency missing) is still listed and
answers with one line, and the others work."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pytest

from hevhil import tools
from hevhil.cli import TOOLS, build_parser, main

DBC = Path(__file__).resolve().parents[1] / "dbc" / "hev_powertrain.dbc"


def test_every_tool_module_is_a_command() -> None:
    modules = {p.stem for p in Path(tools.__file__).parent.iterdir()
               if p.suffix == ".py" and p.stem != "__init__" or (p / "__init__.py").is_file()}
    assert modules == {name for name, _ in TOOLS}


def test_a_command_that_cannot_import_is_listed_and_says_why_in_one_line(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "hevhil.tools.sweep", None)  # importing it fails
    assert "(unavailable)" in build_parser().format_help()
    assert main(["sweep", "--plan", "sweeps/smoke.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith('hevhil: error: command "sweep" is unavailable: "import of '
                          'hevhil.tools.sweep halted') and err.count("\n") == 1
    assert main(["busload", str(DBC)]) == 0  # the others are untouched
    assert "worst-case stuffing" in capsys.readouterr().out


@pytest.mark.parametrize("argv, module, extra", [
    (["report", "--out", "never-written"], "matplotlib", "plot"),
    (["sweep", "--plan", "sweeps/smoke.yaml"], "pandas", "sweep"),
    (["sweep", "--plan", "sweeps/smoke.yaml"], "matplotlib", "sweep"),
])
def test_a_missing_optional_dependency_is_one_line_naming_the_extra_before_any_work(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path,
        argv: list[str], module: str, extra: str) -> None:
    monkeypatch.setitem(sys.modules, module, None)  # not installed
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"hevhil: error: hevhil {argv[0]} needs {module}, not installed here: "
                   f"pip install 'hevhil[{extra}]' (or 'hevhil[all]' for every tool)\n")
    assert not Path("never-written").exists()


def test_the_all_extra_holds_every_tools_extra() -> None:
    import tomllib

    project = tomllib.loads((DBC.parents[1] / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    tools = ("plot", "sweep", "diag", "dashboard", "mdf")
    assert sorted(extras["all"]) == sorted({req for e in tools for req in extras[e]})
    assert any(req.startswith("matplotlib") for req in extras["sweep"])


def _parsers(parser, name):  # type: ignore[no-untyped-def]
    yield name, parser
    for action in parser._actions:  # noqa: SLF001 - argparse has no public walk
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for sub, child in action.choices.items():
                yield from _parsers(child, f"{name} {sub}")


def test_every_option_and_argument_of_every_command_has_help_text() -> None:
    missing = [f"{name}: {'/'.join(a.option_strings) or a.dest}"
               for name, parser in _parsers(build_parser(), "hevhil")
               for a in parser._actions  # noqa: SLF001
               if not a.help and a.dest not in ("ignored",)]
    assert missing == []
