#!/usr/bin/env bash
# The whole test suite, set-up included (README's test command; .ci/run runs exactly
# this): the Rust tests, then the downstream checks: `grainlaw table` on a small sweep,
# the scikit-fem programs that solve with its tables (tests/fem/check_table.py,
# check_plastic.py, check_footing.py), the one-element OpenSees test of its materials,
# and the same sweep on a one-node Slurm (tests/slurm/run.sh).
# Ends with one total line, counting each downstream check as one test.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --fem
log=$(mktemp)
fem=$(mktemp -d)
trap 'rm -rf "$log" "$fem"' EXIT
status=0
cargo test --release --workspace 2>&1 | tee "$log" || status=$?
# The downstream checks, each counted as one test: the elastic table
# (check_table.py), the calibrated elasto-plastic law (check_plastic.py), the strip
# footing to failure on it (check_footing.py) and the OpenSees materials written by
# the table (opensees/triaxial.py, one element; --check-dem: the DruckerPrager fitted
# per state within check 1 of the DEM paths in q/p; its ε_v, which one constant
# dilatancy cannot follow, is reported).
fem_passed=0
fem_failed=0
check() {
    local name=$1
    shift
    if "$@"; then
        fem_passed=$((fem_passed + 1))
        echo "test fem::$name ... ok"
    else
        fem_failed=$((fem_failed + 1))
        echo "test fem::$name ... FAILED"
    fi
}
if ./target/release/grainlaw table tests/fem/small_sweep.toml --out "$fem" --quiet; then
    check check_table .venv-fem/bin/python tests/fem/check_table.py "$fem"
    check check_plastic .venv-fem/bin/python tests/fem/check_plastic.py "$fem"
    check check_footing .venv-fem/bin/python tests/fem/check_footing.py "$fem"
    check opensees_triaxial .venv-fem/bin/python "$fem/opensees/triaxial.py" --check-dem
    # The same sweep on a one-node Slurm started here (tests/slurm/run.sh: submitted,
    # one array task cancelled, resumed, merged), byte-identical to the table above;
    # skipped, and said so, where Slurm cannot be started.
    slurm=0
    bash tests/slurm/run.sh tests/fem/small_sweep.toml "$fem" || slurm=$?
    if [ "$slurm" -eq 0 ]; then
        fem_passed=$((fem_passed + 1))
        echo "test slurm::table ... ok"
    elif [ "$slurm" -eq 77 ]; then
        echo "test slurm::table ... skipped: Slurm cannot be started on this machine"
    else
        fem_failed=$((fem_failed + 1))
        echo "test slurm::table ... FAILED"
    fi
else
    fem_failed=5
    echo "test fem::table ... FAILED (no table: the five downstream checks did not run)"
fi
awk -v ok="$fem_passed" -v bad="$fem_failed" '/^test result:/ { p += $4; f += $6 }
    END { p += ok; f += bad; printf "%d passed, %d failed\n", p, f }' "$log"
[ "$status" -eq 0 ] && [ "$fem_failed" -eq 0 ]
