"""The `cosim` entry point: --help and --version work as installed, bad subcommands exit 2."""

import subprocess
import sys

import pytest

from cosim import __version__

pytestmark = pytest.mark.process


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cosim", *args], capture_output=True, text=True, timeout=120
    )


def test_version():
    r = cosim("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"cosim {__version__}"


def test_help_lists_subcommands():
    r = cosim("--help")
    assert r.returncode == 0
    assert "bench" in r.stdout


def test_unknown_subcommand_exits_2_without_traceback():
    r = cosim("no-such-command")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
