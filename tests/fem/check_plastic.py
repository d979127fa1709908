"""Elasto-plastic downstream check of a grainlaw table with scikit-fem (issue 14).

    python tests/fem/check_plastic.py DIR [--strict]

DIR is the output of `grainlaw table` on a sweep with drained triaxial and oedometric
paths: DIR/params.json `calibration.drucker_prager_states` (one parameter set per
state) and `calibration.drucker_prager` (one per class of states, dense and/or loose),
and DIR/calibration/NAME_STATE.csv (the DEM path in the axisymmetric invariants,
compression positive, with the Rust calibration's own prediction in the
`drucker_prager_state_*` and `drucker_prager_*` columns).

The law (README, "Calibrated elasto-plastic laws"), as a return-mapping material point
in 3D (stress tension positive as in the tables; p = −tr σ/3, q = √(3/2) |s|):
f = q − η(ξ)(p + a), η(ξ) = η_cs + (η_p − η_cs) e^(−r_s ξ) − (η_p − η_0) e^(−ξ/ξ_h);
flow Δε^p = Δλ [(3/2) s/q + (d(ξ)/3) 1], d(ξ) = d_p e^(−r_s ξ) − (d_p − d_0) e^(−ξ/ξ_h),
ξ += Δλ; isotropic
elasticity with the state's probed K and G. Backward Euler: one scalar equation in Δλ
(bracketed secant), radial return in the deviatoric plane; `Law.update` and its
finite-difference tangent `Law.tangent` take many points at once (check_footing.py
imports them).

A homogeneous block (unit cube, one trilinear hexahedron, symmetry rollers on
x = 0, y = 0, z = 0), loaded as the DEM was, solved by Newton's method with the
tangent of the material update (finite differences of the return mapping, 1e-7):
(a) drained triaxial: the top pushed down along the DEM's axial strain, the lateral
    faces under the state's constant σ_r; compared are q/p and ε_v against ε_a;
(b) oedometric: lateral faces on rollers too, the top along the DEM's axial strain
    through its loading branch (beyond q/p = 0.3, where the elastic table stops);
    compared are q/p and p.
Errors are relative to the DEM curve's largest magnitude (a volumetric strain through
zero is measured against its range), the largest up to the DEM's peak q/p and over the
whole path.

Two levels, both printed:
1. verification (always asserted): the FEM reproduces the calibrated law's own
   prediction written by the Rust calibration to 1e-4 (the same law and the same 4
   substeps per DEM row; what differs is the FEM's Newton tolerance, 1e-9 of the
   residual, and the finite-difference tangent);
2. the issue's acceptance against the DEM: 5 % up to the peak and 10 % at the end for
   triaxial, 5 % for the oedometric path. Asserted with the sets per state
   (`calibration.drucker_prager_states`, each fitted to its state's triaxial and
   furthest oedometric paths together, as a laboratory calibrates on both tests):
   check 1 on the triaxial paths, check 2 on the oedometric ones. Reported for the sets
   per class (one set over the sweep's decade of p, fitted to the triaxial paths alone:
   the oedometers are its predictions), which miss by a few per cent (VALIDATION.md
   gives by how much); --strict asserts those too.
"""
import csv
import json
import sys
from pathlib import Path

import numpy as np
from skfem import Basis, BilinearForm, ElementHex1, ElementVector, LinearForm, MeshHex, asm, condense, solve
from scipy.sparse import csr_matrix
from skfem.helpers import sym_grad

PAIRS = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]


@LinearForm
def INTERNAL(v, w):
    e = sym_grad(v)
    return sum(w[f"s{i}{j}"] * e[i, j] for i in range(3) for j in range(3))


@BilinearForm
def TANGENT(u, v, w):
    eu, ev = sym_grad(u), sym_grad(v)
    vu = [eu[a, b] * (1 if a == b else 2) for a, b in PAIRS]
    vv = [ev[a, b] * (1 if a == b else 2) for a, b in PAIRS]
    return sum(w[f"c{i}{j}"] * vu[j] * vv[i] for i in range(6) for j in range(6))


SUBSTEPS = 4  # per DEM row, as the Rust calibration integrates the law


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


class Law:
    def __init__(self, params):
        v = {p["symbol"]: p["value"] for p in params}
        self.eta0, self.eta_p, self.eta_cs = v["eta0"], v["eta_p"], v["eta_cs"]
        self.xi_h, self.r_s, self.d0, self.d_p, self.a = v["xi_h"], v["r_s"], v["d0"], v["d_p"], v["a"]

    def _decays(self, xi):
        return np.exp(-xi / abs(self.xi_h)), np.exp(-xi * self.r_s)

    def eta(self, xi):
        h, s = self._decays(xi)
        return self.eta_cs + (self.eta_p - self.eta_cs) * s - (self.eta_p - self.eta0) * h

    def dil(self, xi):
        h, s = self._decays(xi)
        return self.d_p * s - (self.d_p - self.d0) * h

    def update(self, sig, xi, deps, k, g, apex="refuse"):
        """σ (n×3×3, tension positive), ξ (n) after the strain increments deps (n×3×3)
        at n points at once; k, g scalars or (n). At each point, the elastic trial, then
        the backward Euler f(Δλ) = q_tr − 3GΔλ − η(ξ+Δλ)(p_tr + K d(ξ+Δλ) Δλ + a) = 0 by
        the Illinois variant of regula falsi on [0, q_tr/(3G)] (the end where q reaches
        0). No root there means p past the apex p = −a: refused (apex="refuse"), or
        (apex="return") the stress returned to the apex, σ = a 1 with the whole trial
        deviator plastic, which the strip footing's Newton iterates may visit."""
        n = len(xi)
        k = np.broadcast_to(np.asarray(k, dtype=float), (n,))
        g = np.broadcast_to(np.asarray(g, dtype=float), (n,))
        eye = np.eye(3)
        tr = np.trace(deps, axis1=1, axis2=2)[:, None, None]
        s_tr = sig + k[:, None, None] * tr * eye + 2 * g[:, None, None] * (deps - tr / 3 * eye)
        p_tr = -np.trace(s_tr, axis1=1, axis2=2) / 3
        dev = s_tr + p_tr[:, None, None] * eye
        q_tr = np.sqrt(1.5 * np.sum(dev * dev, axis=(1, 2)))
        sig_out, xi_out = s_tr, np.array(xi, dtype=float)
        pl = np.flatnonzero(~(q_tr - self.eta(xi) * (p_tr + self.a) <= 0))
        if pl.size == 0:
            return sig_out, xi_out
        xs, qt, pt, kk, gg = xi[pl], q_tr[pl], p_tr[pl], k[pl], g[pl]

        def f(dl, i):
            x = xs[i] + dl
            return qt[i] - 3 * gg[i] * dl - self.eta(x) * (pt[i] + kk[i] * self.dil(x) * dl + self.a)

        every = np.arange(pl.size)
        lo, hi = np.zeros(pl.size), qt / (3 * gg)
        flo, fhi = f(lo, every), f(hi, every)
        beyond = fhi >= 0
        if np.any(beyond) and apex != "return":
            i = int(np.flatnonzero(beyond)[0])
            raise SystemExit(f"return mapping: no root (p {pt[i]:.4g}, q {qt[i]:.4g}): beyond the apex")
        dl = hi.copy()
        side = np.zeros(pl.size, dtype=int)
        act = every[~beyond]
        for _ in range(200):  # Illinois, on the points still bracketing
            if act.size == 0:
                break
            x = (lo[act] * fhi[act] - hi[act] * flo[act]) / (fhi[act] - flo[act])
            fx = f(x, act)
            dl[act] = x
            done = (fx == 0) | (hi[act] - lo[act] <= 1e-15 * np.maximum(np.abs(x), 1e-300))
            up = ~done & ((fx > 0) == (flo[act] > 0))
            down = ~done & ~up
            i = act[up]
            lo[i], flo[i] = x[up], fx[up]
            fhi[i[side[i] == -1]] *= 0.5
            side[i] = -1
            i = act[down]
            hi[i], fhi[i] = x[down], fx[down]
            flo[i[side[i] == 1]] *= 0.5
            side[i] = 1
            act = act[~done]
        p = pt + kk * self.dil(xs + dl) * dl
        out = dev[pl] * (1 - 3 * gg * dl / qt)[:, None, None] - p[:, None, None] * eye
        out[beyond] = self.a * eye
        sig_out[pl] = out
        xi_out[pl] = xs + dl
        return sig_out, xi_out

    def tangent(self, sig, xi, de, k, g, pairs=PAIRS, apex="refuse"):
        """σ and ξ after de at n points (as `update`) and the algorithmic tangent dσ/dε
        on `pairs` (Voigt, engineering shear: a pair (a, b), a ≠ b, perturbs ε_ab and
        ε_ba by h/2), (n, len(pairs), len(pairs)), by forward differences of the return
        mapping with h = 1e-7 of the largest strain increment (at least 1e-11)."""
        s, x = self.update(sig, xi, de, k, g, apex)
        h = 1e-7 * max(1e-4, float(np.max(np.abs(de))))
        tan = np.empty((len(xi), len(pairs), len(pairs)))
        for j, (a, b) in enumerate(pairs):
            dd = de.copy()
            if a == b:
                dd[:, a, a] += h
            else:
                dd[:, a, b] += h / 2
                dd[:, b, a] += h / 2
            s2, _ = self.update(sig, xi, dd, k, g, apex)
            for i, (c, m) in enumerate(pairs):
                tan[:, i, j] = (s2[:, c, m] - s[:, c, m]) / h
        return s, x, tan


_UNIT_FORMS = []


def unit_forms(basis, shape):
    """The internal force and tangent forms assembled for unit uniform fields (one per
    component), the same for every block: made once."""
    if not _UNIT_FORMS:
        one = np.ones(shape)
        zero = np.zeros(shape)
        _UNIT_FORMS.append(np.array([[asm(INTERNAL, basis, **{
            f"s{i}{j}": one if (i, j) == (a, b) else zero for i in range(3) for j in range(3)})
            for b in range(3)] for a in range(3)]))
        _UNIT_FORMS.append(np.array([[asm(TANGENT, basis, **{
            f"c{i}{j}": one if (i, j) == (a, b) else zero for i in range(6) for j in range(6)}).toarray()
            for b in range(6)] for a in range(6)]))
    return _UNIT_FORMS


class Block:
    """The unit cube, one hexahedron (the state is homogeneous); every quadrature point
    carries (σ, ξ)."""

    def __init__(self, law, k, g, sigma0):
        self.mesh = MeshHex.init_tensor(*[np.linspace(0, 1, 2)] * 3)
        self.basis = Basis(self.mesh, ElementVector(ElementHex1()))
        shape = self.basis.interpolate(np.zeros(self.basis.N)).grad.shape[2:]
        self.npts = int(np.prod(shape))
        self.shape = shape
        self.sig = np.tile(sigma0, (self.npts, 1, 1))
        self.xi = np.zeros(self.npts)
        self.law, self.k, self.g = law, k, g
        self.u = np.zeros(self.basis.N)
        self.unit_internal, self.unit_tangent = unit_forms(self.basis, shape)
        dofs = self.basis.get_dofs
        self.d = {
            "x0": dofs(lambda x: np.isclose(x[0], 0)).nodal["u^1"],
            "y0": dofs(lambda x: np.isclose(x[1], 0)).nodal["u^2"],
            "z0": dofs(lambda x: np.isclose(x[2], 0)).nodal["u^3"],
            "x1": dofs(lambda x: np.isclose(x[0], 1)).nodal["u^1"],
            "y1": dofs(lambda x: np.isclose(x[1], 1)).nodal["u^2"],
            "top": dofs(lambda x: np.isclose(x[2], 1)).nodal["u^3"],
        }

    def _strains(self, du):
        g = self.basis.interpolate(du).grad  # (3, 3, nel, nqp)
        e = 0.5 * (g + g.transpose(1, 0, 2, 3))
        return e.reshape(3, 3, -1).transpose(2, 0, 1)

    def _material(self, de):
        """Stresses and algorithmic tangents (Voigt 6×6, engineering shear) per point."""
        # A homogeneous block has one state at every point: the law is evaluated once
        # when the strain increments agree (and, with them, the stored states).
        same = np.max(np.abs(de - de[0])) <= 1e-12 * max(float(np.max(np.abs(de))), 1e-300) \
            and np.max(np.abs(self.sig - self.sig[0])) <= 1e-12 * float(np.max(np.abs(self.sig)))
        if same:
            sig, xi, tan = self.law.tangent(self.sig[:1], self.xi[:1], de[:1], self.k, self.g)
            rep = lambda a: np.repeat(a, self.npts, axis=0)
            return rep(sig), rep(xi), rep(tan), True
        sig, xi, tan = self.law.tangent(self.sig, self.xi, de, self.k, self.g)
        return sig, xi, tan, False

    def step(self, top_disp, lateral=None):
        """One load increment: the top to `top_disp` (absolute, compression negative);
        lateral faces under the traction `lateral` (tension positive), or on rollers if
        None. Newton on the displacement increment."""
        fixed = [self.d["x0"], self.d["y0"], self.d["z0"], self.d["top"]]
        if lateral is None:
            fixed += [self.d["x1"], self.d["y1"]]
        fixed = np.unique(np.concatenate(fixed))
        du = np.zeros(self.basis.N)
        du[self.d["top"]] = top_disp - self.u[self.d["top"]]
        internal = INTERNAL
        for it in range(30):
            sig, xi, tan, same = self._material(self._strains(du))
            if same:
                # Uniform fields: the forms are linear in σ and in the tangent, so their
                # assembled unit forms (made once) combine to the same vector and matrix.
                r = np.einsum("ab,abn->n", sig[0], self.unit_internal)
            else:
                fields = {f"s{i}{j}": sig[:, i, j].reshape(self.shape) for i in range(3) for j in range(3)}
                r = asm(internal, self.basis, **fields)
            if lateral is not None:
                # The lateral traction (tension positive) on x = 1 and y = 1: a quarter
                # of the unit face on each of its four nodes.
                for side in ("x1", "y1"):
                    r[self.d[side]] -= lateral / 4
            free = np.setdiff1d(np.arange(self.basis.N), fixed)
            res = np.linalg.norm(r[free])
            scale = np.linalg.norm(r) + 1e-300
            if res <= 1e-9 * scale:
                break
            if same:
                kmat = csr_matrix(np.einsum("ij,ijmn->mn", tan[0], self.unit_tangent))
            else:
                kw = {f"c{i}{j}": tan[:, i, j].reshape(self.shape) for i in range(6) for j in range(6)}
                kmat = asm(TANGENT, self.basis, **kw)
            du += solve(*condense(kmat, -r, D=fixed))
        else:
            raise SystemExit(f"block: Newton did not converge (residual {res:.3e} of {scale:.3e})")
        self.sig, self.xi = sig, xi
        self.u += du

    def invariants(self):
        s = self.sig.mean(axis=0)
        sa, sr = -s[2, 2], -(s[0, 0] + s[1, 1]) / 2
        ev = -(self.u[self.d["x1"]].mean() + self.u[self.d["y1"]].mean() + self.u[self.d["top"]].mean())
        return (sa + 2 * sr) / 3, sa - sr, ev


def errors(dem, fem, peak):
    scale = np.max(np.abs(dem)) or 1.0
    e = np.abs(np.asarray(fem) - dem) / scale
    return float(np.max(e[: peak + 1])), float(np.max(e))


def run_path(law, el, csvpath, triaxial, column):
    d = read_csv(csvpath)
    k, g = el["bulk"], el["shear"]
    p0, q0 = d["p"][0], d["q"][0]
    sr0 = p0 - q0 / 3
    sa0 = sr0 + q0
    sigma0 = -np.diag([sr0, sr0, sa0])
    block = Block(law, k, g, sigma0)
    n = len(d["eps_a"])
    if not triaxial:
        # The loading branch: up to the largest axial strain.
        n = int(np.argmax(d["eps_a"])) + 1
    out = [(p0, q0, 0.0)]
    for i in range(1, n):
        for s in range(1, SUBSTEPS + 1):
            ea = d["eps_a"][i - 1] + (d["eps_a"][i] - d["eps_a"][i - 1]) * s / SUBSTEPS
            block.step(-ea, lateral=-sr0 if triaxial else None)
        out.append(block.invariants())
    p, q, ev = (np.array(c) for c in zip(*out))
    eta_dem = d["q"][:n] / d["p"][:n]
    peak = int(np.argmax(eta_dem))
    second = (d["eps_v"][:n], ev) if triaxial else (d["p"][:n], p)
    res = {
        "eta": errors(eta_dem, q / p, peak),
        "vol": errors(second[0], second[1], peak),
    }
    # Verification against the Rust calibration's prediction of the same law.
    ref_eta = d[f"{column}_stress_ratio"][:n]
    ref_v = d[f"{column}_eps_v"][:n] if triaxial else d[f"{column}_p"][:n]
    res["verify"] = max(errors(ref_eta, q / p, n - 1)[1], errors(ref_v, second[1], n - 1)[1])
    res["curves"] = (d["eps_a"][:n], eta_dem, q / p, second[0], second[1])
    return res


def picture(curves, png):
    """DEM and FEM q/p and ε_v (or p) against ε_a, a panel per kind of path."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no picture")
        return
    kinds = sorted({k for k, _, _ in curves})
    fig, axes = plt.subplots(2, len(kinds), figsize=(5.5 * len(kinds), 7), squeeze=False)
    for col, kind in enumerate(kinds):
        for k, name, (ea, eta_d, eta_f, v_d, v_f) in curves:
            if k != kind:
                continue
            line, = axes[0, col].plot(ea, eta_d, lw=0.8, label=f"{name} DEM")
            axes[0, col].plot(ea, eta_f, "--", color=line.get_color(), lw=1.2, label="FEM")
            axes[1, col].plot(ea, v_d, lw=0.8, color=line.get_color())
            axes[1, col].plot(ea, v_f, "--", color=line.get_color(), lw=1.2)
        axes[0, col].set_title(f"{kind}: DEM (solid), scikit-fem Drucker–Prager (dashed)")
        axes[0, col].set_ylabel("q/p")
        axes[1, col].set_ylabel("ε_v" if kind == "triaxial" else "p")
        axes[1, col].set_xlabel("ε_a")
        axes[0, col].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    print(f"picture: {png}")


def main():
    args = sys.argv[1:]
    if not args:
        raise SystemExit(__doc__)
    out = Path(args[0])
    strict = "--strict" in args
    cal = json.loads((out / "params.json").read_text()).get("calibration", {})
    # (kind, its sets, the CSV columns of the Rust prediction)
    kinds = [
        ("per state", cal.get("drucker_prager_states", []), "drucker_prager_state"),
        ("per class", cal.get("drucker_prager", []), "drucker_prager"),
    ]
    if not kinds[0][1]:
        raise SystemExit(f"{out}/params.json: no calibration.drucker_prager_states (the sweep needs triaxial paths and probes)")
    verify_fail, accept_fail, reported, curves = [], [], [], []
    for kind, sets, column in kinds:
        for st in sets:
            law = Law(st["parameters"])
            for el in st["elastic"]:
                name = el["path"]
                triaxial = name.startswith("triaxial")
                path = out / "calibration" / f"{name}.csv"
                r = run_path(law, el, path, triaxial, column)
                second = "ε_v" if triaxial else "p"
                lim_peak, lim_end = (0.05, 0.10) if triaxial else (0.05, 0.05)
                ok = r["eta"][0] <= lim_peak and r["vol"][0] <= lim_peak and r["eta"][1] <= lim_end and r["vol"][1] <= lim_end
                print(f"{'(a) triaxial' if triaxial else '(b) oedometric'} {name} [set {kind}: {st['states']}]: "
                      f"q/p to the peak {r['eta'][0]:.3f}, whole path {r['eta'][1]:.3f}; "
                      f"{second} to the peak {r['vol'][0]:.3f}, whole path {r['vol'][1]:.3f} "
                      f"(issue: {lim_peak:.2f}/{lim_end:.2f}: {'met' if ok else 'NOT met'}); "
                      f"FEM vs calibrated law {r['verify']:.1e}")
                if kind == "per state":
                    curves.append(("triaxial" if triaxial else "oedometric", f"{st['states']} {name}", r["curves"]))
                if not r["verify"] <= 1e-4:
                    verify_fail.append(f"{name} ({kind})")
                # Asserted: checks 1 and 2 with the sets per state (each fitted to its
                # state's paths); the sets per class are reported (VALIDATION.md says
                # by how much they miss), --strict asserts them.
                asserted = strict or kind == "per state"
                if not ok:
                    (accept_fail if asserted else reported).append(f"{name} ({kind})")
    picture(curves, out / "plastic.png")
    print(f"verification (FEM = calibrated law within 1e-4): {'passed' if not verify_fail else 'FAILED ' + ', '.join(verify_fail)}")
    print(f"acceptance against the DEM (issue 14 tolerances), asserted: "
          f"{len(accept_fail)} path(s) outside: {', '.join(accept_fail) or 'none'}")
    print(f"reported (sets per class; --strict asserts them): "
          f"{len(reported)} path(s) outside: {', '.join(reported) or 'none'}")
    if verify_fail or accept_fail:
        sys.exit(1)


if __name__ == "__main__":
    main()
