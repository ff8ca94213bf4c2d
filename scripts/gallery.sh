#!/usr/bin/env bash
# Regenerate the gallery of docs/results.md: the integrated scenario (paper §5.5) in one
# process, and the §3.6 pressure bench (sine target).
#
#   scripts/gallery.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p plant -- -q run scenarios/integrated.toml --out docs/gallery
bench=$(mktemp -d)
trap 'rm -rf "$bench"' EXIT
cargo run --release -q -p plant -- -q run scenarios/pressure-sine.toml --out "$bench" >/dev/null
cp "$bench/bench_pressures.png" docs/gallery/
rm -f docs/gallery/*.svg docs/gallery/timeseries.csv docs/gallery/bus.log
