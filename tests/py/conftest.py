import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


def cargo_run(*args):
    """Run a cargo target of this workspace and return its stdout."""
    return subprocess.run(["cargo", "run", "-q", *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout
