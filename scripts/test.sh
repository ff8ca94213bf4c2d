#!/usr/bin/env bash
# The project's one test command (README: "Test"); .ci/run calls it.
#
#   scripts/test.sh
#
# 1. cargo test --workspace: unit, golden-vector and in-process system tests (no vcan needed);
# 2. pytest tests/py: the DBCs against cantools, E2E against autosar-e2e, and the
#    vcan tests, which run in User-Mode Linux when this kernel has no CAN
#    (scripts/vcan-run.sh, scripts/uml.sh), and skip with one line where neither
#    can be had. Needs the packages .ci/run installs.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p vcu -p hcu -p mcu -p plant
cargo test --workspace
python3 -m pytest -q tests/py
