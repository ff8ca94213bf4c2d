#!/usr/bin/env bash
# Regenerate the gallery of docs/results.md: the integrated scenario (paper §5.5) in one
# process, the §3.6 pressure bench (sine target) and the split-μ stop.
#
#   scripts/gallery.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q --bin plant -- -q run scenarios/integrated.toml --out docs/gallery
bench=$(mktemp -d)
trap 'rm -rf "$bench"' EXIT
cargo run --release -q --bin plant -- -q run scenarios/pressure-sine.toml --out "$bench" >/dev/null
cp "$bench/bench_pressures.png" docs/gallery/
# Split μ: the car's path and yaw with the HCU's select-low and build-up delay.
cargo run --release -q --bin plant -- -q run scenarios/split-mu.toml --out "$bench/split" >/dev/null
cp "$bench/split/trajectory.png" docs/gallery/split_mu_trajectory.png
cp "$bench/split/yaw.png" docs/gallery/split_mu_yaw.png
# A straight run's yaw and path are flat lines: the split-μ ones stand for them.
rm -f docs/gallery/*.svg docs/gallery/timeseries.csv docs/gallery/bus.log docs/gallery/yaw.png docs/gallery/trajectory.png
