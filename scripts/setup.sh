#!/usr/bin/env bash
# One-time set-up of a fresh Debian/Ubuntu machine for grainlaw; cheap when done.
# - libnetcdf-dev: the netcdf crate links the system netCDF-C (NetCDF tables/fields);
# - netcdf-bin: `ncdump`, to look at them;
# - fonts-dejavu-core: the font of the PNG plots.
# Rust itself (cargo) is assumed; LAMMPS is only a benchmark peer
# (`apt-get install -y lammps` for `grainlaw bench --lammps`).
set -euo pipefail
need=()
for pkg in libnetcdf-dev netcdf-bin pkg-config fonts-dejavu-core; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    echo "setup: installing ${need[*]}" >&2
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
fi
