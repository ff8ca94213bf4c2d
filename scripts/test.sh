#!/usr/bin/env bash
# The project's one test command (README: "Test"); .ci/run calls it.
#
#   scripts/test.sh
#
# 1. cargo test --workspace: unit, golden-vector and in-process system tests (no vcan needed);
# 2. pytest tests/py: the DBCs against cantools, E2E against autosar-e2e, and the
#    vcan tests, which run in User-Mode Linux when this kernel has no CAN
#    (scripts/vcan-run.sh, scripts/uml.sh), and skip with one line where neither
#    can be had.
# The Python packages (tests/py/requirements.txt): used where python3 has them (as
# .ci/run installs them), else installed once into .venv. can-utils and User-Mode Linux
# for the vcan tests: .ci/run installs them (apt); without them those tests skip, saying so.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=python3
if ! python3 -c 'import pytest, cantools, can, e2e' 2>/dev/null; then
  if ! .venv/bin/python -c 'import pytest, cantools, can, e2e' 2>/dev/null; then
    echo "test.sh: the Python packages of tests/py are not installed: installing them into .venv" >&2
    python3 -m venv .venv || {
      echo "test.sh: cannot make a venv (Debian: apt install python3-venv); or install them yourself: python3 -m pip install -r tests/py/requirements.txt" >&2
      exit 1
    }
    .venv/bin/python -m pip install -q --disable-pip-version-check -r tests/py/requirements.txt
  fi
  PY=.venv/bin/python
fi
cargo build --release -p vcu -p hcu -p mcu -p rig
cargo test --workspace
"$PY" -m pytest -q tests/py
