#!/usr/bin/env bash
# The whole test suite, set-up included (README's test command; .ci/run runs exactly
# this): the Rust tests, then the downstream check: `grainlaw table` on a small sweep
# and the scikit-fem program that solves with its tables (tests/fem/check_table.py).
# Ends with one total line, counting the FEM check as one test.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --fem
log=$(mktemp)
fem=$(mktemp -d)
trap 'rm -rf "$log" "$fem"' EXIT
status=0
cargo test --release --workspace 2>&1 | tee "$log" || status=$?
fem_ok=0
if ./target/release/grainlaw table tests/fem/small_sweep.toml --out "$fem" --quiet \
    && .venv-fem/bin/python tests/fem/check_table.py "$fem"; then
    fem_ok=1
    echo "test fem::check_table ... ok"
else
    echo "test fem::check_table ... FAILED"
fi
awk -v ok="$fem_ok" '/^test result:/ { p += $4; f += $6 }
    END { p += ok; f += 1 - ok; printf "%d passed, %d failed\n", p, f }' "$log"
[ "$status" -eq 0 ] && [ "$fem_ok" -eq 1 ]
