"""One-element drained triaxial test in OpenSeesPy, replaying the DEM paths.

    python opensees/triaxial.py [--tolerance 0.05] [--md-tolerance 0.10]

Written by `grainlaw table` into OUT/opensees/ beside `materials.json` (the OpenSees
material of each calibrated law, per state) and read with the DEM curves of
OUT/calibration/triaxial_STATE.csv. A unit `stdBrick` (8 nodes, symmetry planes x = 0,
y = 0, z = 0 on rollers) is confined by nodal loads to the state's p0 (stress tension
positive in OpenSees, compression here as in the tables: p > 0, ε_v > 0 compaction),
then compressed along z in displacement control to the DEM path's final axial strain
with the lateral loads held (drained). It prints, per path, the largest error of q/p
and of ε_v against the DEM, relative to the DEM curve's largest magnitude, up to the
DEM's peak q/p and over the whole path, and the q/p it ends at.

The checks that fail (exit status 1):
- DruckerPrager: the material must carry, at the end of the path, the stress ratio it
  was given (`eta_cs` in materials.json: the calibrated law's q/p at the end of the DEM
  paths; within --tolerance): that is what the perfectly plastic OpenSees DruckerPrager
  is, so a wrong translation of the calibrated parameters into OpenSees' (ρ, σ_Y, ρ̄)
  shows here. OpenSees' DruckerPrager hardens in σ_Y only (no frictional hardening or
  softening), so it misses a dense sample's peak by (η_peak − η_cs)/η_peak.
- ManzariDafalias (SANISAND): OpenSees integrates the same law as grainlaw's calibration,
  so its q/p and ε_v must follow grainlaw's own prediction (the `sanisand_*` columns of
  the calibration CSV) within --md-tolerance of the DEM curves' largest magnitudes. Not
  to round-off: OpenSees evaluates G at the void ratio the plastic stage starts from
  (Dafalias & Manzari 2004 at the current one) and adds a residual pressure of
  0.01 P_atm to p in ψ, b0 and the yield function; a parameter out of place or order
  shows as errors of tens of per cent. The
  state is confined in the elastic stage, its void ratio set to the state's (OpenSees
  counts the confinement strain in e), then the plastic stage is switched on. One
  integration point (SSPbrick: the block is homogeneous).
The errors against the DEM are reported, not asserted.
"""
import csv
import json
import math
import sys
from pathlib import Path

import openseespy.opensees as ops

HERE = Path(__file__).resolve().parent


class NotConverged(Exception):
    pass


def replay(material, p0, strains, e_init=None):
    """q/p, ε_v (compression positive, from the confined state) at the axial strains
    `strains` (ascending); `e_init` marks a ManzariDafalias material."""
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 3)
    corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    for i, (x, y, z) in enumerate(corners):
        ops.node(i + 1, float(x), float(y), float(z))
        ops.fix(i + 1, int(x == 0), int(y == 0), int(z == 0))
    ops.nDMaterial(*material)
    sand = e_init is not None
    ops.element("SSPbrick" if sand else "stdBrick", 1, 1, 2, 3, 4, 5, 6, 7, 8, 1)
    for n in (6, 7, 8):
        ops.equalDOF(5, n, 3)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for i, (x, y, z) in enumerate(corners):
        ops.load(i + 1, -p0 / 4 * (x == 1), -p0 / 4 * (y == 1), -p0 / 4 * (z == 1))
    ops.system("FullGeneral")
    ops.numberer("Plain")
    ops.constraints("Transformation")
    if sand:
        # Its explicit integration with error control leaves unbalanced forces of order
        # 1e-5 p0 that a displacement-increment test of 1e-10 cannot meet: 1e-4 of the
        # stress.
        ops.test("NormUnbalance", 1e-4 * p0, 50)
        ops.algorithm("KrylovNewton")
    else:
        ops.test("NormDispIncr", 1e-10, 50)
        ops.algorithm("Newton")
    ops.integrator("LoadControl", 0.1)
    ops.analysis("Static")
    if ops.analyze(10) != 0:
        raise SystemExit("OpenSees: the confinement did not converge")
    if sand:
        ops.setParameter("-val", e_init, "-ele", 1, "voidRatio", str(material[1]))
        ops.updateMaterialStage("-material", material[1], "-stage", 1)
    ops.loadConst("-time", 0.0)
    volume = lambda: -ops.nodeDisp(5, 3) - ops.nodeDisp(2, 1) - ops.nodeDisp(4, 2)
    ev0 = volume()
    ops.timeSeries("Linear", 2)
    ops.pattern("Plain", 2, 2)
    ops.load(5, 0.0, 0.0, -1.0)
    out = []
    done = 0.0
    z0 = ops.nodeDisp(5, 3)
    for target in strains[1:]:
        # Four steps per DEM row; at the perfectly plastic limit the Newton tangent is
        # nearly singular, so a failed step is retried in ten smaller ones with the
        # Krylov–Newton update.
        ops.integrator("DisplacementControl", 5, 3, -(target - done) / 4)
        if ops.analyze(4) != 0:
            # Retried in 10, then 100 smaller steps (the ManzariDafalias' explicit
            # integration is not smooth enough for Newton near its peak).
            ops.algorithm("KrylovNewton")
            for parts, algorithm in ((10, "KrylovNewton"), (100, "KrylovNewton"), (100, "NewtonLineSearch")):
                ops.algorithm(algorithm)
                ops.integrator("DisplacementControl", 5, 3, -(target + ops.nodeDisp(5, 3) - z0) / parts)
                if ops.analyze(parts) == 0:
                    break
            else:
                raise NotConverged(f"the axial step to ε_a = {target:.4g} did not converge")
            ops.algorithm("KrylovNewton")
            if not sand:
                ops.algorithm("Newton")
        done = target
        s = ops.eleResponse(1, "stresses")[:6]
        sa, sr = -s[2], -0.5 * (s[0] + s[1])
        p, q = (sa + 2 * sr) / 3, sa - sr
        out.append((q / p, volume() - ev0))
    return out


def main():
    arg = lambda name, default: float(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else default
    tol, md_tol = arg("--tolerance", 0.05), arg("--md-tolerance", 0.10)
    materials = json.loads((HERE / "materials.json").read_text())
    failed = []
    for m in materials:
        dem_path = HERE.parent / "calibration" / f"{m['path']}.csv"
        with open(dem_path) as f:
            rows = list(csv.DictReader(f))
        ea = [float(r["eps_a"]) for r in rows]
        eta = [float(r["stress_ratio"]) for r in rows]
        ev = [float(r["eps_v"]) for r in rows]
        try:
            got = replay(m["material"], m["p0"], ea, m.get("e_init"))
        except NotConverged as e:
            print(f"opensees {m['model']} {m['path']}: {e}")
            failed.append(f"{m['model']} {m['path']} ({e})")
            continue
        peak = max(range(len(eta)), key=lambda i: eta[i])
        se = max(abs(x) for x in eta)
        sv = max(abs(x) for x in ev) or 1.0

        def err(upto, ref_eta, ref_ev):
            return (max(abs(got[i - 1][0] - ref_eta[i]) / se for i in range(1, upto + 1)),
                    max(abs(got[i - 1][1] - ref_ev[i]) / sv for i in range(1, upto + 1)))

        e_peak, e_end = err(max(peak, 1), eta, ev), err(len(eta) - 1, eta, ev)
        end = got[-1][0]
        line = (f"opensees {m['model']} {m['path']}: q/p to the peak {e_peak[0]:.3f}, at the end "
                f"{e_end[0]:.3f}; ε_v to the peak {e_peak[1]:.3f}, at the end {e_end[1]:.3f} "
                f"(relative to the DEM curves); ends at q/p {end:.4f}")
        if m["model"] == "sanisand":
            own_eta = [float(r["sanisand_stress_ratio"]) for r in rows]
            own_ev = [float(r["sanisand_eps_v"]) for r in rows]
            own = err(len(eta) - 1, own_eta, own_ev)
            print(f"{line}; against grainlaw's SANISAND: q/p {own[0]:.4f}, ε_v {own[1]:.4f}")
            if not max(own) <= md_tol:
                failed.append(f"{m['path']} (ManzariDafalias off grainlaw's SANISAND by {max(own):.3f})")
        else:
            print(f"{line} (η_cs {m['eta_cs']:.4f})")
            if not abs(end - m["eta_cs"]) <= tol * m["eta_cs"]:
                failed.append(f"{m['model']} {m['path']} (does not carry its η_cs)")
    if failed:
        print("FAILED: " + ", ".join(failed))
        sys.exit(1)
    print("opensees: every DruckerPrager carries its critical stress ratio, every "
          "ManzariDafalias follows grainlaw's SANISAND")


if __name__ == "__main__":
    main()
