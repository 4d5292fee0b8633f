"""The documentation runs: every ``python`` block in README and docs/; the API page is current."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def blocks(page: Path) -> list[str]:
    return BLOCK.findall(page.read_text(encoding="utf-8"))


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p)], ids=lambda p: p.name)
def test_code_blocks_run(page, tmp_path, monkeypatch):
    (tmp_path / "robots").symlink_to(ROOT / "robots")  # the snippets use repository paths
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__docs__"}
    for i, code in enumerate(blocks(page)):
        exec(compile(code, f"{page.name}[block {i}]", "exec"), namespace)  # noqa: S102


def test_tutorial_and_readme_have_code():
    assert len(blocks(ROOT / "docs" / "tutorial.md")) >= 5
    assert len(blocks(ROOT / "README.md")) >= 1


def test_api_reference_is_up_to_date():
    res = subprocess.run(
        [sys.executable, "docs/make_api.py", "--check"], cwd=ROOT, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr


def test_readme_commands_are_what_ci_and_make_run():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "make demo" in readme and "make test" in readme
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert re.search(r"^demo:.*\n\t.*examples/panda_admittance.py", makefile, re.M)
    assert re.search(r"^test:.*\n\t.*pytest", makefile, re.M)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(r"^make test$", ci, re.M)
    assert os.access(ROOT / ".ci" / "run", os.X_OK)


def test_linked_files_exist():
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#:]+)\)", page.read_text(encoding="utf-8")):
            assert (page.parent / target).exists(), f"{page.name} links to missing {target}"


COMMAND = re.compile(r"^[ \t]*(?:\.venv/bin/)?sensorless-admittance ((?:.*\\\n)*.*)$", re.M)


def command_lines() -> list[tuple[str, list[str]]]:
    """Every ``sensorless-admittance ...`` command line written out in README and docs/."""
    found = []
    for page in PAGES:
        for match in COMMAND.finditer(page.read_text(encoding="utf-8")):
            text = match.group(1).replace("\\\n", " ").split("#")[0]
            found.append((page.name, text.split()))
    return found


def test_every_command_line_in_the_docs_parses_as_written():
    from sensorless_admittance.app import cli

    lines = command_lines()
    assert len(lines) >= 5
    for page, argv in lines:
        try:
            cli.build_parser().parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{page}: sensorless-admittance {' '.join(argv)} (exit {exc.code})")


def test_the_readme_and_tutorial_command_runs_as_written(tmp_path):
    from sensorless_admittance.app import cli

    (tmp_path / "robots").symlink_to(ROOT / "robots")
    written = [argv for page, argv in command_lines() if page in ("README.md", "tutorial.md")]
    assert written and all(argv == written[0] for argv in written)  # one command, as one
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert cli.main(written[0]) == 0
    finally:
        os.chdir(cwd)
    for name in ("log.npz", "replay.html", "forces.png"):
        assert (tmp_path / "out" / "planar" / name).is_file()
