#!/usr/bin/env bash
# Regenerate the README's gallery: the integrated scenario (paper §5.5) in one process.
#
#   scripts/gallery.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p plant -- -q run scenarios/integrated.toml --out docs/gallery
rm -f docs/gallery/*.svg docs/gallery/timeseries.csv docs/gallery/bus.log
