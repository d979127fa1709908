#!/usr/bin/env bash
# One-time set-up of a fresh Debian/Ubuntu machine for grainlaw; cheap when done.
# - libnetcdf-dev: the netcdf crate links the system netCDF-C (NetCDF tables/fields);
# - netcdf-bin: `ncdump`, to look at them;
# - fonts-dejavu-core: the font of the PNG plots;
# - python3-venv: the virtual environment of the scikit-fem check (tests/fem), made in
#   .venv-fem with the versions pinned in tests/fem/requirements.txt (only by
#   `scripts/setup.sh --fem`, which scripts/test.sh uses);
# - libblas3, liblapack3: the system BLAS/LAPACK that OpenSeesPy's wheel links (--fem).
# Rust itself (cargo) is assumed; LAMMPS is only a benchmark peer
# (`apt-get install -y lammps` for `grainlaw bench --lammps`).
set -euo pipefail
cd "$(dirname "$0")/.."
need=()
pkgs=(libnetcdf-dev netcdf-bin pkg-config fonts-dejavu-core)
[ "${1:-}" = "--fem" ] && pkgs+=(python3-venv libblas3 liblapack3)
for pkg in "${pkgs[@]}"; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    echo "setup: installing ${need[*]}" >&2
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
fi
if [ "${1:-}" = "--fem" ]; then
    stamp=.venv-fem/.requirements
    if ! cmp -s tests/fem/requirements.txt "$stamp" 2>/dev/null; then
        echo "setup: making .venv-fem (scikit-fem, pinned)" >&2
        python3 -m venv .venv-fem
        .venv-fem/bin/pip install -q --disable-pip-version-check -r tests/fem/requirements.txt
        cp tests/fem/requirements.txt "$stamp"
    fi
fi
