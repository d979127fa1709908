"""Downstream check of a grainlaw table with scikit-fem.

    python tests/fem/check_table.py DIR [--tolerance 0.01]

DIR is the output of `grainlaw table`. The law read from DIR/table.csv is hypoelastic
and incremental: dσ = D(p) dε with D the probed elastic Mandel tangent (columns
D_11 … D_66; order xx yy zz yz xz xy, shear components × √2), interpolated linearly in
ln p between the states (held constant outside them). Stress is tension positive,
strain logarithmic and compression negative, as in the tables.

1. Oedometric compression of a block in plane strain (x horizontal, z vertical, y out of
   plane): rollers on the sides and the bottom, the top pushed down in increments, from
   each state's own stress. The FEM's σ_zz and lateral σ_xx along the way are compared
   with the DEM oedometric path of the same state (DIR/paths/oedometric_<state>.csv);
   fails when the largest relative error exceeds the tolerance (default 1 %).
2. A strip footing on a layer (plane strain, the isotropic part of the same law, K(p) and
   G(p), starting from the states' lowest pressure): incremental loading solved with
   Newton's method on the consistent tangent; fails unless every increment converges
   quadratically to a residual of 1e-10. Writes DIR/footing.png (σ_zz and p).

Prints the errors it finds and exits non-zero when a check fails.
"""
import csv
import math
import sys
from pathlib import Path

import numpy as np
from skfem import Basis, BilinearForm, ElementQuad1, ElementVector, LinearForm, MeshQuad, asm, condense, solve
from skfem.helpers import sym_grad

MANDEL = ["xx", "yy", "zz", "yz", "xz", "xy"]
# Plane strain (x, z) in the Mandel order of the tables: in-plane xx, zz, √2 xz.
IN_PLANE = [0, 2, 4]


def plane(e):
    """In-plane Mandel components (xx, zz, √2 xz) of a 2D symmetric-gradient field."""
    return [e[0, 0], e[1, 1], math.sqrt(2.0) * e[0, 1]]


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


class Law:
    """D(p) from the table: the probed elastic tangent per state."""

    def __init__(self, table):
        if "D_11" not in table:
            raise SystemExit("table.csv has no tangent (D_11 …): the sweep needs [sweep.probe]")
        order = np.argsort(table["p"])
        self.lnp = np.log(table["p"][order])
        self.d = np.array([[[table[f"D_{i+1}{j+1}"][k] for j in range(6)] for i in range(6)]
                           for k in order])
        self.k = table["bulk_modulus"][order]
        self.g = table["shear_modulus"][order]

    def _weights(self, p):
        x = np.clip(np.log(np.maximum(p, 1e-300)), self.lnp[0], self.lnp[-1])
        i = np.clip(np.searchsorted(self.lnp, x) - 1, 0, len(self.lnp) - 2)
        t = (x - self.lnp[i]) / (self.lnp[i + 1] - self.lnp[i])
        return i, t

    def tangent(self, p):
        """The 6×6 Mandel D at mean stress p (a scalar)."""
        if len(self.lnp) == 1:
            return self.d[0]
        i, t = self._weights(np.array([p]))
        return (1 - t[0]) * self.d[i[0]] + t[0] * self.d[i[0] + 1]

    def moduli(self, p):
        """K(p), G(p) and their derivatives dK/dp, dG/dp (arrays)."""
        if len(self.lnp) == 1:
            z = np.zeros_like(p)
            return self.k[0] + z, self.g[0] + z, z, z
        i, t = self._weights(p)
        dlnp = self.lnp[i + 1] - self.lnp[i]
        k = (1 - t) * self.k[i] + t * self.k[i + 1]
        g = (1 - t) * self.g[i] + t * self.g[i + 1]
        inside = (np.log(np.maximum(p, 1e-300)) > self.lnp[0]) & (np.log(np.maximum(p, 1e-300)) < self.lnp[-1])
        dk = np.where(inside, (self.k[i + 1] - self.k[i]) / dlnp / p, 0.0)
        dg = np.where(inside, (self.g[i + 1] - self.g[i]) / dlnp / p, 0.0)
        return k, g, dk, dg


def block_mesh(n=4):
    return MeshQuad.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))


def oedometric(law, path, label):
    """Check 1 for one state; returns the largest relative errors (σ_zz, lateral)."""
    mesh = block_mesh()
    basis = Basis(mesh, ElementVector(ElementQuad1()))
    ez = path["strain_zz"] - path["strain_zz"][0]
    s0 = np.array([path[f"stress_{c}"][0] for c in MANDEL])
    s0[3:] *= math.sqrt(2.0)

    def stiffness(d):
        c = d[np.ix_(IN_PLANE, IN_PLANE)]

        @BilinearForm
        def a(u, v, w):
            vu, vv = plane(sym_grad(u)), plane(sym_grad(v))
            return sum(c[i, j] * vu[j] * vv[i] for i in range(3) for j in range(3))

        return asm(a, basis)

    dofs = basis.get_dofs
    sides = np.concatenate([dofs(lambda x: np.isclose(x[0], 0.0)).nodal["u^1"],
                            dofs(lambda x: np.isclose(x[0], 1.0)).nodal["u^1"]])
    bottom = dofs(lambda x: np.isclose(x[1], 0.0)).nodal["u^2"]
    top = dofs(lambda x: np.isclose(x[1], 1.0)).nodal["u^2"]
    fixed = np.unique(np.concatenate([sides, bottom, top]))
    sigma = s0.copy()
    err_z, err_x = 0.0, 0.0

    def strain_increment(d, dez):
        """The FEM solution for a top displacement dez (the block is 1 high): its
        (homogeneous) strain increment, Mandel."""
        du = np.zeros(basis.N)
        du[top] = dez
        du = solve(*condense(stiffness(d), np.zeros(basis.N), x=du, D=fixed))
        g = basis.interpolate(du).grad
        exz = float(np.mean(0.5 * (g[0, 1] + g[1, 0])))
        return np.array([float(np.mean(g[0, 0])), 0.0, float(np.mean(g[1, 1])),
                         0.0, math.sqrt(2.0) * exz, 0.0])

    p_of = lambda s: -np.mean(s[:3])
    for k in range(1, len(ez)):
        sub = 4
        for _ in range(sub):
            dez = (ez[k] - ez[k - 1]) / sub
            # Midpoint rule in p: predictor with D at the start, then D at the midpoint.
            d0 = law.tangent(p_of(sigma))
            predicted = sigma + d0 @ strain_increment(d0, dez)
            d_mid = law.tangent(p_of(0.5 * (sigma + predicted)))
            sigma = sigma + d_mid @ strain_increment(d_mid, dez)
        dem_z = path["stress_zz"][k]
        dem_x = 0.5 * (path["stress_xx"][k] + path["stress_yy"][k])
        fem_x = 0.5 * (sigma[0] + sigma[1])
        err_z = max(err_z, abs(sigma[2] - dem_z) / abs(dem_z))
        err_x = max(err_x, abs(fem_x - dem_x) / abs(dem_x))
    print(f"oedometric {label}: ε_zz to {ez[-1]:.2e}, σ_zz {sigma[2]:.5g} (DEM {path['stress_zz'][-1]:.5g}); "
          f"largest relative error σ_zz {err_z:.2e}, lateral {err_x:.2e}")
    return err_z, err_x


def footing(law, p0, out_png):
    """Check 2: strip footing, Newton on the consistent tangent. Returns max iterations."""
    width, depth, half_b = 4.0, 2.0, 0.25
    mesh = MeshQuad.init_tensor(np.linspace(0, width, 33), np.linspace(0, depth, 17))
    basis = Basis(mesh, ElementVector(ElementQuad1()))
    shape = basis.interpolate(np.zeros(basis.N)).grad.shape[2:]
    # Stress at the quadrature points: (xx, zz, xz, yy), initially isotropic −p0.
    sig = np.zeros((4,) + shape)
    sig[[0, 1, 3]] = -p0
    dofs = basis.get_dofs
    left = dofs(lambda x: np.isclose(x[0], 0.0)).nodal["u^1"]
    right = dofs(lambda x: np.isclose(x[0], width)).nodal["u^1"]
    base = dofs(lambda x: np.isclose(x[1], 0.0)).all()
    foot = dofs(lambda x: np.isclose(x[1], depth) & (x[0] >= width / 2 - half_b - 1e-9)
                & (x[0] <= width / 2 + half_b + 1e-9)).nodal["u^2"]
    fixed = np.unique(np.concatenate([left, right, base, foot]))

    def update(sig_n, grad):
        """Implicit hypoelastic update σ = σ_n + D(p) Δε with p at the end; returns σ and
        the consistent tangent dσ/dΔε in the (xx, zz, √2 xz) basis (plus the yy row)."""
        exx, ezz = grad[0, 0], grad[1, 1]
        exz = 0.5 * (grad[0, 1] + grad[1, 0])
        tr = exx + ezz
        p_n = -(sig_n[0] + sig_n[1] + sig_n[3]) / 3.0
        p = p_n.copy()
        for _ in range(50):  # p = p_n − K(p) tr Δε, by Newton on the scalar
            k, g, dk, dg = law.moduli(p)
            f = p - p_n + k * tr
            p_new = p - f / (1.0 + dk * tr)
            if np.max(np.abs(p_new - p)) <= 1e-14 * np.max(np.abs(p)):
                p = p_new
                break
            p = p_new
        k, g, dk, dg = law.moduli(p)
        dev = np.array([exx - tr / 3, ezz - tr / 3, exz, -tr / 3])
        s = sig_n + np.array([k * tr, k * tr, 0 * tr, k * tr]) + 2 * g * dev
        # dp/dΔε = −K / (1 + K' tr) along (1, 1, 0) in (xx, zz, xz).
        dp = -k / (1.0 + dk * tr)
        basis_e = [np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])]
        c = np.zeros((4, 3) + tr.shape)
        for j, ej in enumerate(basis_e):
            dtr = ej[0] + ej[1]
            ddev = np.array([ej[0] - dtr / 3, ej[1] - dtr / 3, ej[2] / math.sqrt(2.0), -dtr / 3])
            dpj = dp * dtr
            for i in range(4):
                vol = k * dtr if i != 2 else 0.0
                c[i, j] = vol + 2 * g * ddev[i] + (dk * tr * (i != 2) + 2 * dg * dev[i]) * dpj
        c[2] *= math.sqrt(2.0)  # Mandel row for xz
        return s, c

    @LinearForm
    def internal(v, w):
        ev = sym_grad(v)
        return w.s0 * ev[0, 0] + w.s1 * ev[1, 1] + 2 * w.s2 * ev[0, 1]

    @BilinearForm
    def tangent(u, v, w):
        vu, vv = plane(sym_grad(u)), plane(sym_grad(v))
        cw = [[w[f"c{i}{j}"] for j in range(3)] for i in range(3)]
        return sum(cw[i][j] * vu[j] * vv[i] for i in range(3) for j in range(3))

    # Equilibrium of the initial uniform stress needs the top traction −p0: it is kept
    # by writing the residual for the stress change only.
    u = np.zeros(basis.N)
    settlement = 0.02 * half_b * 2
    steps = 10
    worst_iterations = 0
    s_init = sig.copy()
    for n in range(1, steps + 1):
        du = np.zeros(basis.N)
        du[foot] = -settlement / steps
        history = []
        for it in range(25):
            grad = basis.interpolate(u + du).grad - basis.interpolate(u).grad
            s, c = update(sig, grad)
            ds = s - s_init
            r = asm(internal, basis, s0=ds[0], s1=ds[1], s2=ds[2])
            kw = {f"c{i}{j}": c[i if i < 2 else 2, j] for i in range(3) for j in range(3)}
            kmat = asm(tangent, basis, **kw)
            free = np.setdiff1d(np.arange(basis.N), fixed)
            res = np.linalg.norm(r[free])
            history.append(res)
            scale = np.linalg.norm(r) + 1e-300
            if res <= 1e-10 * max(scale, p0 * 1e-3):
                break
            delta = solve(*condense(kmat, -r, D=fixed))
            du += delta
        else:
            raise SystemExit(f"footing: increment {n} did not converge; residuals {history}")
        worst_iterations = max(worst_iterations, len(history))
        grad = basis.interpolate(u + du).grad - basis.interpolate(u).grad
        sig, _ = update(sig, grad)
        u += du
        print(f"footing increment {n}: Newton residuals " + " ".join(f"{h:.1e}" for h in history))
    # Footing load: the reaction under the footing per unit length.
    r = asm(internal, basis, s0=(sig - s_init)[0], s1=(sig - s_init)[1], s2=(sig - s_init)[2])
    load = -np.sum(r[foot])
    print(f"footing: settlement {settlement:.3g} under a strip of width {2 * half_b}; "
          f"load {load:.4g} per unit length; at most {worst_iterations} Newton iterations")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        x = basis.mapping.F(basis.X)  # quadrature points
        fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
        for ax, (values, title) in zip(axes, [(sig[1], "σ_zz (tension positive)"),
                                              (-(sig[0] + sig[1] + sig[3]) / 3, "p")]):
            pc = ax.tricontourf(x[0].ravel(), x[1].ravel(), values.ravel(), 30, cmap="viridis")
            fig.colorbar(pc, ax=ax)
            ax.set_aspect("equal")
            ax.set_title(f"strip footing: {title}")
        fig.tight_layout()
        fig.savefig(out_png, dpi=110)
        print(f"footing: picture {out_png}")
    except ImportError:
        print("footing: matplotlib missing, no picture")
    return worst_iterations


def main():
    args = sys.argv[1:]
    if not args:
        raise SystemExit(__doc__)
    out = Path(args[0])
    tol = float(args[args.index("--tolerance") + 1]) if "--tolerance" in args else 0.01
    table = read_csv(out / "table.csv")
    law = Law(table)
    failed = []
    paths = sorted((out / "paths").glob("oedometric_*.csv"))
    if not paths:
        raise SystemExit(f"{out}/paths: no oedometric_*.csv (the sweep needs an oedometric path)")
    worst = 0.0
    for p in paths:
        ez, ex = oedometric(law, read_csv(p), p.stem.removeprefix("oedometric_"))
        worst = max(worst, ez, ex)
    print(f"check 1 (oedometric): largest relative error {worst:.2e} (tolerance {tol:.0e})")
    if not worst <= tol:
        failed.append("oedometric")
    footing(law, float(np.min(table["p"])), out / "footing.png")
    print("check 2 (footing): Newton converged in every increment")
    if failed:
        print("FAILED: " + ", ".join(failed))
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
