"""The code passes the project's static checks: ruff (lint, docstrings, SLF001, format), mypy."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PATHS = ["src", "tests", "examples", "benchmarks", "docs"]


def tool(name, *args):
    exe = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    assert exe, f"{name} is part of the test extra: pip install -e '.[test]'"
    return subprocess.run([exe, *args], cwd=ROOT, capture_output=True, text=True)


def test_ruff_check():
    res = tool("ruff", "check", *PATHS)
    assert res.returncode == 0, res.stdout + res.stderr


def test_ruff_format():
    res = tool("ruff", "format", "--check", *PATHS)
    assert res.returncode == 0, res.stdout + res.stderr


def test_no_module_touches_another_modules_private_names():
    # selected in pyproject.toml too; checked here on its own so that it cannot be dropped
    res = tool("ruff", "check", "--select", "SLF001", "src")
    assert res.returncode == 0, res.stdout + res.stderr


def test_mypy_strict_defs_on_src():
    res = tool("mypy", "--config-file", "pyproject.toml")  # files = src, disallow_untyped_defs
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Success" in res.stdout
