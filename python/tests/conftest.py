"""Shared fixtures: the command-line binary the Python render is checked against."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The `roulette` binary: $ROULETTE_BIN, else target/release/roulette (built if absent)."""
    env = os.environ.get("ROULETTE_BIN")
    if env:
        return pathlib.Path(env)
    path = REPO / "target" / "release" / "roulette"
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=REPO, check=True)
    return path


def run_cli(cli, args, cwd, check=True):
    """Runs the command line; returns the completed process (stderr captured)."""
    p = subprocess.run([str(cli), *args], cwd=cwd, capture_output=True, text=True)
    if check:
        assert p.returncode == 0, p.stderr
    return p
