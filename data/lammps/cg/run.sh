#!/usr/bin/env bash
# Regenerates the LAMMPS reference dumps of this folder (needs `apt-get install lammps`).
# The pressures are taken from the thermo lines of the logs into pressure_TAG.txt.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
zcat "$here/../../packings/pack_N1000.data.gz" > "$work/pack_N1000.data"
cd "$work"
for run in "0.0 200 100 frictionless" "0.5 200 100 frictional" "0.5 0 0 undamped"; do
    set -- $run
    tag=$4
    lmp -in "$here/crosscheck.in" -var xmu "$1" -var gn "$2" -var gt "$3" -var tag "$tag" \
        -log "log_$tag.txt" -screen none
    # thermo block: "Step Time c_pvir[1] ... Volume" header, then rows until "Loop time".
    awk '/^ *Step Time/ {on=1; print "# step time pxx pyy pzz pxy pxz pyz volume"; next}
         /^Loop time/ {on=0} on' "log_$tag.txt" > "$here/pressure_$tag.txt"
    gzip -9 -c "atoms_$tag.dump" > "$here/atoms_$tag.dump.gz"
    gzip -9 -c "pairs_$tag.dump" > "$here/pairs_$tag.dump.gz"
done
