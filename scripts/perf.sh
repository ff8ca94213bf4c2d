#!/usr/bin/env bash
# Build in release and print the performance table (docs/performance.md).
#
#   scripts/perf.sh [--runs N]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --bin plant
cargo build --release -q -p plant --example profile
exec python3 scripts/perf.py "$@"
