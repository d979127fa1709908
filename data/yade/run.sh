#!/usr/bin/env bash
# grainlaw vs YADE: periodic triaxial compression of one prepared state, same law
# (linear springs, Coulomb friction, no dashpots). Needs `apt-get install yade`.
# Usage: bash data/yade/run.sh [OUTDIR]   (about 2 min per code on one core)
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-out/yade}
mkdir -p "$out"
cargo build --release -q
# The prepared state: data/scenes/triaxial.toml's frictionless preparation to p = 100.
./target/release/grainlaw run data/scenes/triaxial.toml --out "$out/prep" --threads 1
sed "s|PREPARED|$(realpath "$out/prep/prepared.data")|" data/yade/triaxial_undamped.toml > "$out/undamped.toml"
./target/release/grainlaw run "$out/undamped.toml" --out "$out/grainlaw" --threads 1
yade -n -x data/yade/triaxial.py "$out/prep/prepared.data" "$out/grainlaw/summary.json" \
    "$out/yade.csv" > "$out/yade.log" 2>&1
python3 data/yade/compare.py "$out/grainlaw/series.csv" "$out/yade.csv"
