"""The run fingerprint: what a run directory's trials were made with.

Beyond the definition's digest it covers the code (the package version and a SHA-256 of every
source and data file of the packages `cosim`, `aircraft`, `powertrain`, `lever`; `git describe`
is recorded beside it when the source is a git checkout, for the reader only), the content of
every scenario file the conditions read (built-in or not) and the pilot parameters of every
condition. Resuming into a directory whose fingerprint differs in any part is refused with the
part named (exit code 2), so that rows made with different code or inputs are never mixed.
"""

from __future__ import annotations

import hashlib
import subprocess
from functools import cache
from importlib import metadata, resources
from pathlib import Path

PACKAGES = ("cosim", "aircraft", "powertrain", "lever")
SOURCE_SUFFIXES = (".py", ".toml", ".xml", ".json", ".csv")


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@cache
def source_hash() -> str:
    """SHA-256 over every source/data file of the simulation packages (path and content)."""
    h = hashlib.sha256()
    for pkg in PACKAGES:
        root = Path(str(resources.files(pkg)))
        for f in sorted(root.rglob("*")):
            if f.suffix in SOURCE_SUFFIXES and f.is_file() and "__pycache__" not in f.parts:
                h.update(f"{pkg}/{f.relative_to(root).as_posix()}\0".encode())
                h.update(f.read_bytes())
    return h.hexdigest()


@cache
def git_describe() -> str:
    """`git describe --always --dirty` of the checkout holding the package, or ""."""
    root = Path(str(resources.files("cosim"))).parent
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def code_version() -> dict[str, str]:
    try:
        version = metadata.version("flightdeck-cosim")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return {"package_version": version, "source_sha256": source_hash()}
