"""One-element drained triaxial test in OpenSeesPy, replaying the DEM paths.

    python opensees/triaxial.py [--tolerance 0.05] [--md-tolerance 0.10]
                                [--cc-tolerance 0.05] [--cc-end-tolerance 0.10]
                                [--check-dem]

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
- DruckerPrager per state (`drucker_prager_state`, fitted by grainlaw to the state's
  triaxial path in OpenSees' own parameters): OpenSees must follow grainlaw's replay of
  the same material (the `opensees_drucker_prager_*` columns of the calibration CSV)
  within 1e-8 of the DEM curves' largest magnitudes: both integrate the same backward
  Euler return mapping in four steps per DEM row. Check 1 against the DEM (5 % up to
  the peak, 10 % over the whole path, which the fit minimises the largest weighted
  error of) is printed for q/p and for ε_v, met or not; with --check-dem
  (scripts/test.sh on the CI sweep) its q/p part is asserted wherever a material like
  it can meet it. Its strength only hardens (H, K_∞ ≥ 0), and on a drained triaxial
  path (σ_r held) q/p = η_o + K_iso (1 − η_o/3)/(σ_r + K_iso/3) rises with K_iso, so
  its q/p never falls: where the DEM's q/p falls after its peak by more than
  0.05 + 0.10 of its largest magnitude, the errors at the peak and at the lowest row
  after it cannot both be within check 1, and the q/p part is reported with that
  fall. Its ε_v part is
  reported: one constant dilatancy cannot follow a dense sample's contraction, then
  dilation fading to the critical state, nor a loose one's contraction to the end, and
  on the CI sweep's p300 it misses ε_v on four realisations (seeds) in five while q/p
  holds on all (VALIDATION.md, "Check 1 over realisations").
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
- BoundingCamClay (Modified Cam-Clay): on the normally consolidated states (p_c within
  5 % of the yield stress through the state, `normally_consolidated` in materials.json)
  the bounding surface is Cam-Clay's yield surface and the stress is on it, so q/p and
  ε_v must follow grainlaw's own Cam-Clay (the `modified_cam_clay_*` columns) within
  --cc-tolerance up to the DEM's peak and --cc-end-tolerance over the whole path
  (check 1's 5 % and 10 %, relative to the DEM curves' largest magnitudes). Not to
  round-off: its shear modulus is constant (G at p0) and its 1 + e fixed at 1 + e0. On
  an overconsolidated state it is plastic inside the bounding surface and cannot pass
  q/p = M there, so Cam-Clay's elastic range and dry-side peak are not followed: the
  errors are reported, a step that does not converge too. The element is confined to
  the DEM's initial stress (p0, q0) in the elastic stage (materialState 0), then
  switched to 1; every corner moves with node 7 in the directions it is free in, so
  the element stays homogeneous with no hourglass mode (OpenSees' SSPbrick sets its
  stabilisation from the material's tangent when it is built, which BoundingCamClay
  leaves at zero).
The other errors against the DEM are reported, not asserted.
"""
import csv
import json
import math
import sys
from pathlib import Path

import openseespy.opensees as ops

HERE = Path(__file__).resolve().parent
# OpenSees' DruckerPrager and grainlaw's replay of it integrate the same return mapping
# (backward Euler, four steps per DEM row): what differs is OpenSees' Newton tolerance
# (1e-10 of the displacement increment): measured 3e-12 on the CI sweep.
VERIFY = 1e-8


class NotConverged(Exception):
    pass


CORNERS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]


def cam_clay_element(material):
    """A BoundingCamClay SSPbrick in the elastic stage; returns its tag. Its
    materialState is one flag for the class, 1 at start, and a material point built
    while it is 1 integrates plastically at zero strain before p_o is set: NaN. Set
    to 0 through a first element; OpenSees 3.7.1 leaves p_o unset even then, so a
    copy whose memory holds a NaN there starts NaN: build again (the failed ones kept
    until one works, so that their memory is not reused) up to ten times."""
    ops.element("SSPbrick", 1, 1, 2, 3, 4, 5, 6, 7, 8, 1)
    ops.setParameter("-val", 0, "-ele", 1, "materialState")
    tags = [1]
    for tag in range(2, 12):
        ops.nDMaterial(material[0], tag, *material[2:])
        ops.element("SSPbrick", tag, 1, 2, 3, 4, 5, 6, 7, 8, tag)
        tags.append(tag)
        if all(math.isfinite(s) for s in ops.eleResponse(tag, "stresses")):
            break
    else:
        raise NotConverged("BoundingCamClay started with NaN stresses ten times")
    for tag in tags[:-1]:
        ops.remove("element", tag)
    for i, (x, y, z) in enumerate(CORNERS):
        dofs = [d + 1 for d, c in enumerate((x, y, z)) if c == 1]
        if i + 1 != 7 and dofs:
            ops.equalDOF(7, i + 1, *dofs)
    return tags[-1]


def replay(material, p0, strains, e_init=None, q0=0.0):
    """q/p, ε_v (compression positive, from the confined state) at the axial strains
    `strains` (ascending); `e_init` marks a ManzariDafalias material, `q0` the initial
    deviatoric stress (BoundingCamClay)."""
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 3)
    corners = CORNERS
    for i, (x, y, z) in enumerate(corners):
        ops.node(i + 1, float(x), float(y), float(z))
        ops.fix(i + 1, int(x == 0), int(y == 0), int(z == 0))
    ops.nDMaterial(*material)
    sand = e_init is not None
    cam = material[0] == "BoundingCamClay"
    if cam:
        element, control = cam_clay_element(material), 7
    else:
        element, control = 1, 5
        ops.element("SSPbrick" if sand else "stdBrick", 1, 1, 2, 3, 4, 5, 6, 7, 8, 1)
        for n in (6, 7, 8):
            ops.equalDOF(5, n, 3)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    radial, axial = p0 - q0 / 3, p0 + 2 * q0 / 3
    for i, (x, y, z) in enumerate(corners):
        ops.load(i + 1, -radial / 4 * (x == 1), -radial / 4 * (y == 1), -axial / 4 * (z == 1))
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
    if cam:
        ops.setParameter("-val", 1, "-ele", element, "materialState")
    ops.loadConst("-time", 0.0)
    volume = lambda: -ops.nodeDisp(5, 3) - ops.nodeDisp(2, 1) - ops.nodeDisp(4, 2)
    ev0 = volume()
    ops.timeSeries("Linear", 2)
    ops.pattern("Plain", 2, 2)
    ops.load(control, 0.0, 0.0, -1.0)
    out = []
    done = 0.0
    z0 = ops.nodeDisp(control, 3)
    for target in strains[1:]:
        # Four steps per DEM row; at the perfectly plastic limit the Newton tangent is
        # nearly singular, so a failed step is retried in ten smaller ones with the
        # Krylov–Newton update.
        ops.integrator("DisplacementControl", control, 3, -(target - done) / 4)
        if ops.analyze(4) != 0:
            # Retried in 10, then 100 smaller steps (the ManzariDafalias' explicit
            # integration is not smooth enough for Newton near its peak).
            for parts, algorithm in ((10, "KrylovNewton"), (100, "KrylovNewton"), (100, "NewtonLineSearch")):
                ops.algorithm(algorithm)
                ops.integrator("DisplacementControl", control, 3, -(target + ops.nodeDisp(control, 3) - z0) / parts)
                if ops.analyze(parts) == 0:
                    break
            else:
                raise NotConverged(f"the axial step to ε_a = {target:.4g} did not converge")
            ops.algorithm("KrylovNewton" if sand else "Newton")
        done = target
        s = ops.eleResponse(element, "stresses")[:6]
        sa, sr = -s[2], -0.5 * (s[0] + s[1])
        p, q = (sa + 2 * sr) / 3, sa - sr
        out.append((q / p, volume() - ev0))
    return out


def main():
    arg = lambda name, default: float(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else default
    tol, md_tol = arg("--tolerance", 0.05), arg("--md-tolerance", 0.10)
    cc_tol, cc_end_tol = arg("--cc-tolerance", 0.05), arg("--cc-end-tolerance", 0.10)
    check_dem = "--check-dem" in sys.argv
    materials = json.loads((HERE / "materials.json").read_text())
    failed = []
    for m in materials:
        dem_path = HERE.parent / "calibration" / f"{m['path']}.csv"
        with open(dem_path) as f:
            rows = list(csv.DictReader(f))
        ea = [float(r["eps_a"]) for r in rows]
        eta = [float(r["stress_ratio"]) for r in rows]
        ev = [float(r["eps_v"]) for r in rows]
        held = m.get("normally_consolidated", True)
        try:
            got = replay(m["material"], m["p0"], ea, m.get("e_init"), m.get("q0", 0.0))
        except NotConverged as e:
            print(f"opensees {m['model']} {m['path']}: {e}")
            if held:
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
        elif m["model"] == "modified_cam_clay":
            own_eta = [float(r["modified_cam_clay_stress_ratio"]) for r in rows]
            own_ev = [float(r["modified_cam_clay_eps_v"]) for r in rows]
            own_peak = err(max(peak, 1), own_eta, own_ev)
            own_end = err(len(eta) - 1, own_eta, own_ev)
            state = ("normally consolidated" if held else
                     f"overconsolidated, p_c/p_y = {m['overconsolidation']:.3g}: reported")
            print(f"{line}; against grainlaw's Cam-Clay: q/p {own_peak[0]:.4f} to the peak, "
                  f"{own_end[0]:.4f} at the end, ε_v {own_peak[1]:.4f}, {own_end[1]:.4f} ({state})")
            if held and not (max(own_peak) <= cc_tol and max(own_end) <= cc_end_tol):
                failed.append(f"{m['path']} (BoundingCamClay off grainlaw's Cam-Clay by "
                              f"{max(own_peak):.3f} to the peak, {max(own_end):.3f} at the end)")
        elif m["model"] == "drucker_prager_state":
            own_eta = [float(r["opensees_drucker_prager_stress_ratio"]) for r in rows]
            own_ev = [float(r["opensees_drucker_prager_eps_v"]) for r in rows]
            own = err(len(eta) - 1, own_eta, own_ev)
            strength = e_peak[0] <= 0.05 and e_end[0] <= 0.10
            dilatancy = e_peak[1] <= 0.05 and e_end[1] <= 0.10
            fall = (eta[peak] - min(eta[peak:])) / se
            reachable = fall <= 0.05 + 0.10
            word = lambda ok: "met" if ok else "NOT met"
            print(f"{line}; against grainlaw's replay of the same material: q/p {own[0]:.1e}, "
                  f"ε_v {own[1]:.1e}; issue check 1 (0.05 to the peak, 0.10 at the end): "
                  f"q/p {word(strength)}, ε_v {word(dilatancy)}; the DEM's q/p falls by "
                  f"{fall:.3f} after its peak"
                  + ("" if reachable else " (more than 0.15: no hardening-only material "
                     "meets check 1 in q/p on it, reported)"))
            if not max(own) <= VERIFY:
                failed.append(f"{m['path']} (DruckerPrager off grainlaw's replay by {max(own):.2e})")
            if check_dem and reachable and not strength:
                failed.append(f"{m['path']} (DruckerPrager per state misses check 1 in q/p against the DEM)")
        else:
            print(f"{line} (η_cs {m['eta_cs']:.4f})")
            if not abs(end - m["eta_cs"]) <= tol * m["eta_cs"]:
                failed.append(f"{m['model']} {m['path']} (does not carry its η_cs)")
    if failed:
        print("FAILED: " + ", ".join(failed))
        sys.exit(1)
    models = {m["model"].split("_")[0] for m in materials}
    held = [m for m in materials if m["model"] == "modified_cam_clay" and m["normally_consolidated"]]
    done = [text for key, text in (
        ("drucker", "every DruckerPrager carries its critical stress ratio, and every one fitted "
                    "per state follows grainlaw's replay of it"
                    + (" and the DEM's q/p within check 1 where the DEM's fall after its peak "
                       "lets a hardening-only material" if check_dem else "")),
        ("sanisand", "every ManzariDafalias follows grainlaw's SANISAND"),
        ("modified", f"the BoundingCamClay of the {len(held)} normally consolidated states "
                     "follows grainlaw's Cam-Clay" if held else
                     "no state is normally consolidated: BoundingCamClay reported only"),
    ) if key in models]
    print("opensees: " + "; ".join(done))


if __name__ == "__main__":
    main()
