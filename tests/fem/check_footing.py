"""A strip footing loaded to failure on the calibrated Drucker–Prager law, against
Prandtl's bearing capacity (issue 14, check 3), with scikit-fem.

    python tests/fem/check_footing.py DIR [--states dense] [--meshes 16x8,32x16,64x32]

DIR is the output of `grainlaw table` on a sweep with drained triaxial paths and probes:
DIR/params.json `calibration.drucker_prager` (the set of `--states`, by default the dense
one, else the first).

The material. The calibrated law's friction angle φ = asin(3η/(6+η)) is the
Mohr–Coulomb angle whose triaxial compression q/p is the law's η; the perfectly plastic
variant takes η at the end of the fitted paths (`phi_end_deg`, the strength a footing
mobilises at large strain; the same choice as the OpenSees material) and the law's
attraction a, i.e. the Mohr–Coulomb cohesion c = a tan φ (negative when a < 0: an
envelope with a negative intercept). A footing is plane strain, where Drucker–Prager
matches Mohr–Coulomb at collapse only with the plane-strain constants of Drucker &
Prager (1952, Q. Appl. Math. 10, 157–165): √J₂ = k − α I₁ with α = tan φ/√(9 + 12 tan²φ),
k = 3c/√(9 + 12 tan²φ), which in the law's form f = q − η(p + a) is
η_ps = 3 tan φ / √(3 + 4 tan²φ) with the same apex, a = c cot φ. Flow is associated
(d = η_ps in check_plastic's flow rule): Prandtl's solution is for an associated,
rigid-perfectly plastic Mohr–Coulomb material, and the limit theorems that make the
FE limit load comparable with it hold for associated flow only (the calibrated
dilatancy, ψ < φ, would lower the limit load by an amount no closed form gives).
Elasticity: the probed K and G of the lowest-pressure state. The return mapping is
check_plastic's `Law` (imported), vectorised over the quadrature points, with its
finite-difference algorithmic tangent.

The problem. Weightless soil under the surcharge q0 = p of the lowest-pressure state,
initially isotropic σ = −q0 1. Prandtl (1920, Nachr. Ges. Wiss. Göttingen, 74–85) and
Reissner (1924, Proc. 1st Int. Congr. Appl. Mech., Delft, 295–311):
q_u = c N_c + q0 N_q, N_q = e^(π tan φ) tan²(45° + φ/2), N_c = (N_q − 1) cot φ,
which holds for c < 0 too while q0 + c cot φ = q0 + a > 0 (Caquot's theorem of
corresponding states: the material is a cohesionless one under the all-round
pressure c cot φ more). Half the footing (width B, symmetric about x = 0) on a
domain 1.5 times the Prandtl mechanism's surface extent wide and twice its depth deep:
rollers on x = 0 and x = L, the base fixed, the surcharge on the surface beside the
footing (it is in equilibrium with the initial stress, so the residual is written for
the stress change only). The footing is rigid and smooth: its nodes are pushed down
(settlement δ) and free to move sideways. Displacement control, increments of a fifth
of the elastic settlement under q_u (measured by a first, elastic increment), each by
Newton's method (the previous increment as predictor, a backtracking line search,
converged at 1e-8 of the force scale), halved when Newton fails, until a plateau: the
load rises by less than 0.2 % over the last quarter of the settlement (at most 60
increments). The limit load is the footing pressure at the plateau.

Elements: 8-node serendipity quadrilaterals with 2×2 (reduced) Gauss integration.
Low-order elements lock under the plastic volume change of associated Mohr–Coulomb
flow and give no limit load or a far too high one (Sloan & Randolph 1982, Int. J.
Numer. Anal. Meth. Geomech. 6, 47–76; de Borst & Vermeer 1984, Géotechnique 34,
199–210); 8-node quadrilaterals with reduced integration give bearing capacity factors
close to Prandtl's (Griffiths 1982, Géotechnique 32, 195–202). Three nested meshes,
each the previous one's elements bisected (16×8, 32×16, 64×32 by default), graded from
the footing's edge where the stress is singular.

Asserted (exit 1 otherwise): every mesh reaches the plateau; the finest mesh's limit
load within 10 % of q_u; the error |q_lim − q_u|/q_u decreasing with every refinement.
The 10 %: FE limit loads of Mohr–Coulomb footings lie above the exact value and
converge slowly with mesh size, the more so the larger φ (de Borst & Vermeer 1984;
Sloan & Randolph 1982: the singularity at the footing's edge and the fan of the
mechanism need many elements); the issue's figure, kept although these meshes do
better (VALIDATION.md), because the trend is the stronger assertion. Writes DIR/footing_plastic.png: the plastic zone at
collapse on the finest mesh with the Prandtl mechanism, the load–settlement curves with
q_u, and the limit load against the mesh size.
"""
import json
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
from scipy.sparse import bmat, coo_matrix, diags, vstack
from scipy.sparse.linalg import splu
from skfem import Basis, ElementQuadS2, ElementVector, MeshQuad

sys.path.insert(0, str(Path(__file__).resolve().parent))
from check_plastic import Law  # noqa: E402

# In-plane strain and stress components of plane strain in x (horizontal) and z
# (vertical, up), y out of plane: xx, zz, xz (engineering shear), as the law's pairs.
PLANE = [(0, 0), (2, 2), (0, 2)]
TOL_FINEST = 0.10
INCREMENTS = 5  # load increments per elastic settlement under q_u
PLATEAU = 0.002  # largest relative rise of the load over the last quarter of the settlement


def refuse(msg):
    raise SystemExit(f"check_footing: {msg}")


def material(st):
    """The perfectly plastic, associated plane-strain Drucker–Prager of a calibrated set:
    (Law, φ in degrees, c, a, η_ps)."""
    derived = {p["symbol"]: p["value"] for p in st.get("derived", [])}
    v = {p["symbol"]: p["value"] for p in st["parameters"]}
    if "phi_end_deg" not in derived or "a" not in v:
        refuse(f"drucker_prager [{st['states']}]: no phi_end_deg or a in params.json")
    phi = derived["phi_end_deg"]
    if not 0.0 < phi < 90.0:
        refuse(f"drucker_prager [{st['states']}] phi_end_deg = {phi}: outside (0, 90)")
    t = math.tan(math.radians(phi))
    eta = 3 * t / math.sqrt(3 + 4 * t * t)  # Drucker & Prager (1952), plane strain
    a = v["a"]
    law = Law([{"symbol": s, "value": x} for s, x in [
        ("eta0", eta), ("eta_p", eta), ("eta_cs", eta), ("xi_h", 1.0), ("r_s", 0.0),
        ("d0", eta), ("d_p", eta), ("a", a)]])
    return law, phi, a * t, a, eta


def prandtl(phi, c, q0):
    """Prandtl–Reissner q_u = c N_c + q0 N_q and the factors."""
    t = math.tan(math.radians(phi))
    nq = math.exp(math.pi * t) * math.tan(math.radians(45 + phi / 2)) ** 2
    nc = (nq - 1) / t
    return c * nc + q0 * nq, nq, nc


def mechanism(phi, b):
    """Prandtl's mechanism of a smooth strip footing of half width b (centre x = 0,
    surface z = 0): its outer boundary, the active wedge's edge from the apex under the
    centre, the log spiral r = r0 e^(θ tan φ) about the footing's edge through 90°, the
    passive wedge's edge to the surface; and the rays bounding the fan."""
    w = math.radians(45 + phi / 2)
    t = math.tan(math.radians(phi))
    r0 = b / math.cos(w)
    om_a = -(math.pi - w)  # direction from the edge (b, 0) to the apex
    om = np.linspace(om_a, om_a + math.pi / 2, 60)
    r = r0 * np.exp((om - om_a) * t)
    sx, sz = b + r * np.cos(om), r * np.sin(om)
    x_end = b + 2 * r[-1] * math.cos(math.pi / 4 - math.radians(phi) / 2)
    outer = (np.concatenate([[0.0], sx, [x_end]]), np.concatenate([[-b * math.tan(w)], sz, [0.0]]))
    rays = [([b, sx[0]], [0, sz[0]]), ([b, sx[-1]], [0, sz[-1]])]
    return outer, rays, x_end, float(-np.min(sz))


def graded(n_fine, b, length, n):
    """n + 1 node coordinates on [0, length]: n_fine equal elements on [0, b], then a
    geometric growth from that size to `length` (ratio solved by bisection)."""
    h = b / n_fine
    m = n - n_fine
    if m <= 0:
        return np.linspace(0.0, length, n + 1)
    span = length - b
    lo, hi = 1.0, 10.0
    for _ in range(200):
        r = 0.5 * (lo + hi)
        total = h * m if abs(r - 1) < 1e-12 else h * (r ** m - 1) / (r - 1)
        lo, hi = (r, hi) if total < span else (lo, r)
    sizes = h * r ** np.arange(m)
    sizes *= span / sizes.sum()
    return np.concatenate([np.linspace(0.0, b, n_fine + 1), b + np.cumsum(sizes)])


def bisect(x, times):
    for _ in range(times):
        x = np.sort(np.concatenate([x, 0.5 * (x[1:] + x[:-1])]))
    return x


class Footing:
    """The half domain on one mesh: 8-node quadrilaterals, 2×2 Gauss points, each with
    (σ 3×3, ξ); strains and forces through the B operators of the basis."""

    def __init__(self, xs, zs, b, law, k, g, q0):
        self.mesh = MeshQuad.init_tensor(xs, zs)
        self.basis = Basis(self.mesh, ElementVector(ElementQuadS2()), intorder=2)
        nel, nqp = self.basis.dx.shape
        self.n = nel * nqp
        self.w = self.basis.dx.ravel()
        rows = np.arange(self.n).reshape(nel, nqp)
        comps = {"xx": [], "zz": [], "xz": []}
        for i in range(self.basis.Nbfun):
            gr = self.basis.basis[i][0].grad  # (component, derivative, element, point)
            cols = np.repeat(self.basis.element_dofs[i][:, None], nqp, axis=1)
            for key, val in (("xx", gr[0, 0]), ("zz", gr[1, 1]), ("xz", gr[0, 1] + gr[1, 0])):
                comps[key].append((rows.ravel(), cols.ravel(), val.ravel()))
        self.B = []
        for key in ("xx", "zz", "xz"):
            r, c, v = (np.concatenate(t) for t in zip(*comps[key]))
            self.B.append(coo_matrix((v, (r, c)), shape=(self.n, self.basis.N)).tocsr())
        self.Bs = vstack(self.B).tocsr()
        self.BsT = self.Bs.T.tocsr()
        L, H = xs[-1], -zs[0]
        dofs = self.basis.get_dofs
        self.foot = dofs(lambda x: np.isclose(x[1], 0.0) & (x[0] <= b + 1e-9)).all("u^2")
        fixed = [dofs(lambda x: np.isclose(x[0], 0.0)).all("u^1"),
                 dofs(lambda x: np.isclose(x[0], L)).all("u^1"),
                 dofs(lambda x: np.isclose(x[1], -H)).all(), self.foot]
        self.fixed = np.unique(np.concatenate(fixed))
        self.free = np.setdiff1d(np.arange(self.basis.N), self.fixed)
        self.Bf = self.Bs[:, self.free].tocsr()
        self.BfT = self.Bf.T.tocsr()
        self.law, self.k, self.g, self.q0, self.b = law, k, g, q0, b
        self.sig0 = np.tile(-q0 * np.eye(3), (self.n, 1, 1))
        self.sig = self.sig0.copy()
        self.xi = np.zeros(self.n)
        self.u = np.zeros(self.basis.N)
        self.apex_points = 0
        self.last, self.last_dz = None, 0.0

    def yield_ratio(self):
        """f/(η(p + a)) at every point: 0 at yield (and at the apex), −1 on the
        isotropic axis."""
        s = self.sig
        p = -np.trace(s, axis1=1, axis2=2) / 3
        dev = s + p[:, None, None] * np.eye(3)
        q = np.sqrt(1.5 * np.sum(dev * dev, axis=(1, 2)))
        strength = self.law.eta(self.xi) * (p + self.law.a)
        return np.divide(q - strength, strength, out=np.zeros(self.n), where=strength > 0)

    def strains(self, du):
        e = np.zeros((self.n, 3, 3))
        exx, ezz, gxz = (B @ du for B in self.B)
        e[:, 0, 0], e[:, 2, 2] = exx, ezz
        e[:, 0, 2] = e[:, 2, 0] = gxz / 2
        return e

    def internal(self, sig):
        ds = sig - self.sig0
        return self.BsT @ np.concatenate([self.w * ds[:, a, b] for a, b in PLANE])

    def newton_step(self, tan, r):
        """The free dofs' Newton correction: K_ff δu_f = −r_f with K = Bᵀ D B. The
        tangent of associated flow is symmetric (to the finite differences' 1e-9):
        SuperLU in its symmetric mode with a minimum-degree ordering of Aᵀ + A, about
        twice as fast here as the default."""
        d = bmat([[diags(self.w * tan[:, i, j]) for j in range(3)] for i in range(3)], format="csr")
        k = (self.BfT @ d @ self.Bf).tocsc()
        out = np.zeros(self.basis.N)
        out[self.free] = splu(k, permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True}).solve(-r[self.free])
        return out

    def pressure(self, r):
        """Footing pressure: the surcharge's share plus the reaction of the stress change."""
        return self.q0 - np.sum(r[self.foot]) / self.b

    def residual(self, du, with_tangent):
        de = self.strains(du)
        if with_tangent:
            sig, xi, tan = self.law.tangent(self.sig, self.xi, de, self.k, self.g, pairs=PLANE, apex="return")
        else:
            (sig, xi), tan = self.law.update(self.sig, self.xi, de, self.k, self.g, apex="return"), None
        return sig, xi, tan, self.internal(sig)

    def step(self, dz):
        """The footing down by dz more; Newton on the increment, from the previous
        increment scaled as the predictor, with a backtracking line search on the free
        residual's norm. Returns the pressure or None when Newton does not converge in
        30 iterations (the state is kept)."""
        du = self.last * (dz / self.last_dz) if self.last_dz else np.zeros(self.basis.N)
        du[self.foot] = -dz
        sig, xi, tan, r = self.residual(du, True)
        for _ in range(30):
            res = np.linalg.norm(r[self.free])
            if not np.isfinite(res):
                return None
            if res <= 1e-8 * max(np.linalg.norm(r), self.q0 * self.b):
                self.apex_points = int(np.sum(np.abs(sig - self.law.a * np.eye(3)).max(axis=(1, 2)) == 0))
                self.dxi = xi - self.xi
                self.sig, self.xi = sig, xi
                self.u += du
                self.last, self.last_dz = du, dz
                return self.pressure(r)
            step = self.newton_step(tan, r)
            alpha = 1.0
            for _ in range(6):
                trial = self.residual(du + alpha * step, False)
                if np.linalg.norm(trial[3][self.free]) < res:
                    break
                alpha /= 2
            du = du + alpha * step
            sig, xi, tan, r = self.residual(du, True)
        return None


def load(fe, ds, qs, delta_el, max_steps=60):
    """The settlement–pressure curve (ds, qs so far) continued to the plateau:
    (settlements, pressures, plateau reached, increments halved)."""
    dz = delta_el / INCREMENTS
    cuts = 0
    while len(ds) <= max_steps:
        q = fe.step(dz)
        if q is None:
            dz /= 2
            cuts += 1
            if dz < delta_el * 1e-4:
                return np.array(ds), np.array(qs), False, cuts
            continue
        ds.append(ds[-1] + dz)
        qs.append(q)
        d = np.array(ds)
        back = np.searchsorted(d, 0.75 * d[-1])
        if d[-1] >= 2 * delta_el and len(ds) > 8 and (qs[-1] - qs[back]) <= PLATEAU * qs[-1]:
            return d, np.array(qs), True, cuts
    return np.array(ds), np.array(qs), False, cuts


def parse_meshes(text):
    out = []
    for item in text.split(","):
        try:
            nx, nz = (int(v) for v in item.lower().split("x"))
        except ValueError:
            refuse(f"--meshes {text!r}: each mesh is NXxNZ (e.g. 16x8)")
        if nx < 8 or nx % 4 or nz < 2:
            refuse(f"--meshes {item}: NX a multiple of 4 and at least 8, NZ at least 2")
        out.append((nx, nz))
    if len(out) < 2:
        refuse(f"--meshes {text}: at least two meshes (the trend is asserted)")
    for (a, b), (c, d) in zip(out, out[1:]):
        if (c, d) != (2 * a, 2 * b):
            refuse(f"--meshes {text}: each mesh the previous one bisected (NX and NZ doubled)")
    return out


def stress_unit(params):
    try:
        units = tomllib.loads(params.get("sweep", "")).get("units", "reduced")
    except tomllib.TOMLDecodeError:
        units = "reduced"
    return "Pa" if units == "SI" else "σ₀"


def picture(runs, qu, mech, b, unit, png):
    """Left: the finest mesh at collapse, elements at yield (at least half their points)
    in grey and, coloured, those that flow in the last increment (their mean plastic
    shear strain increment Δξ per settlement increment Δδ/B at least 0.01, log scale),
    with Prandtl's mechanism as a line. Middle: the
    load–settlement curves (markers) and q_u (line). Right: the limit load against the
    element size at the footing's edge (markers) and q_u (line)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import PolyCollection
        from matplotlib.colors import LogNorm
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch
        from matplotlib.ticker import FixedLocator, NullLocator
        from mpl_toolkits.axes_grid1 import make_axes_locatable
    except ImportError:
        print("matplotlib missing: no picture")
        return
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"]  # Tableau, as outputs::plot
    model = "#222222"
    MARKERS = ["o", "s", "^"]
    B = 2 * b
    fig = plt.figure(figsize=(20, 5.6))
    grid = fig.add_gridspec(1, 3, width_ratios=[2.0, 1, 1], wspace=0.42)
    ax = fig.add_subplot(grid[0])
    fe, name = runs[-1]["fe"], runs[-1]["name"]
    mesh, nqp = fe.mesh, fe.basis.dx.shape[1]
    rate = (fe.dxi / (fe.last_dz / B)).reshape(-1, nqp).mean(axis=1)
    at_yield = (fe.yield_ratio() >= -1e-9).reshape(-1, nqp).mean(axis=1) >= 0.5
    lo, hi = 1e-2, 1e2
    flowing = rate >= lo
    polys = mesh.p[:, mesh.t].transpose(2, 1, 0) / B
    ax.add_collection(PolyCollection(polys[at_yield & ~flowing], facecolors="#d9d9d9", edgecolors="none"))
    pc = PolyCollection(polys[flowing], array=np.clip(rate[flowing], lo, hi), cmap="viridis",
                        norm=LogNorm(vmin=lo, vmax=hi), edgecolors="none")
    ax.add_collection(pc)
    (ox, oz), rays, x_end, depth = mech
    ax.plot(ox / B, oz / B, color="#d62728", lw=1.8)
    for rx, rz in rays:
        ax.plot(np.array(rx) / B, np.array(rz) / B, color="#d62728", lw=1.0, ls="--")
    ax.plot([0, b / B], [0, 0], color="black", lw=5, solid_capstyle="butt")
    ax.set_xlim(0, mesh.p[0].max() / B)
    ax.set_ylim(mesh.p[1].min() / B, 0.05)
    ax.set_aspect("equal")
    ax.set_xlabel("distance from the footing's centre x/B (–)")
    ax.set_ylabel("height above the surface z/B (–)")
    ax.set_title(f"plastic zone at collapse, mesh {name}")
    ax.legend(handles=[Patch(facecolor="#d9d9d9", label="at yield, not flowing"),
                       Line2D([], [], color="#d62728", lw=1.8, label="Prandtl mechanism (fan dashed)"),
                       Line2D([], [], color="black", lw=5, label="footing (half width)")],
              loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False, fontsize=9)
    cax = make_axes_locatable(ax).append_axes("right", size="2%", pad=0.1)
    fig.colorbar(pc, cax=cax).set_label("flow in the last increment Δξ/(Δδ/B) (–)")
    ax = fig.add_subplot(grid[1])
    for i, run in enumerate(runs):
        ax.plot(run["d"] / B, run["q"], MARKERS[i % 3], ms=4, color=palette[i], label=f"FEM {run['name']}")
    xmax = max(run["d"][-1] for run in runs) / B
    ax.plot([0, 1.03 * xmax], [qu, qu], color=model, lw=1.6, label="Prandtl–Reissner q_u")
    ax.set_xlim(0, 1.03 * xmax)
    ax.set_ylim(0, 1.1 * max(qu, max(run["q"].max() for run in runs)))
    ax.set_xlabel("settlement δ/B (–)")
    ax.set_ylabel(f"footing pressure q ({unit})")
    ax.set_title("load–settlement")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False, fontsize=9)
    ax = fig.add_subplot(grid[2])
    h = np.array([run["h"] / B for run in runs])
    ql = np.array([run["q_lim"] for run in runs])
    for i in range(len(runs)):
        ax.plot(h[i], ql[i], MARKERS[i % 3], ms=7, color=palette[i], label=f"FEM {runs[i]['name']}")
    span = [h.min() / 1.4, h.max() * 1.4]
    ax.plot(span, [qu, qu], color=model, lw=1.6, label="Prandtl–Reissner q_u")
    ax.plot(span, [qu * (1 + TOL_FINEST)] * 2, color=model, lw=1.0, ls=":", label="tolerance of the finest mesh")
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(h))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xticklabels([f"{v:.3g}" for v in h])
    ax.set_xlim(*span)
    ax.set_ylim(min(ql.min(), qu) - 0.02 * qu, qu * (1 + TOL_FINEST) + 0.02 * qu)
    ax.set_xlabel("element size at the footing's edge h/B (–)")
    ax.set_ylabel(f"limit load q_lim ({unit})")
    ax.set_title("mesh refinement")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False, fontsize=9)
    for a in fig.axes:
        if a is not cax:
            a.grid(color="#e5e5e5", lw=0.6)
            a.set_axisbelow(True)
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"picture: {png}")


def option(args, name, default):
    if name not in args:
        return default
    i = args.index(name)
    if i + 1 >= len(args):
        refuse(f"{name}: needs a value")
    return args[i + 1]


def main():
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        raise SystemExit(__doc__)
    out = Path(args[0])
    states = option(args, "--states", None)
    meshes = parse_meshes(option(args, "--meshes", "16x8,32x16,64x32"))
    start = time.time()
    if not (out / "params.json").is_file():
        refuse(f"{out}/params.json: not found (DIR is the output of `grainlaw table`)")
    params = json.loads((out / "params.json").read_text())
    sets = params.get("calibration", {}).get("drucker_prager", [])
    if not sets:
        refuse(f"{out}/params.json: no calibration.drucker_prager (the sweep needs triaxial paths and probes)")
    names = [s["states"] for s in sets]
    if states is None:
        st = sets[names.index("dense")] if "dense" in names else sets[0]
    elif states in names:
        st = sets[names.index(states)]
    else:
        refuse(f"--states {states}: params.json has {', '.join(names)}")
    law, phi, c, a, eta = material(st)
    el = min(st["elastic"], key=lambda e: e["p"])
    q0, k, g = el["p"], el["bulk"], el["shear"]
    if not q0 + a > 0:
        refuse(f"q0 + a = {q0:.4g} + ({a:.4g}) = {q0 + a:.4g}: must be > 0 "
               "(the surcharge beyond the apex: neither Prandtl's solution nor the law has strength there)")
    qu, nq, nc = prandtl(phi, c, q0)
    sin = math.sin(math.radians(phi))
    print(f"law [{st['states']}]: φ = {phi:.3f}° (η = {6 * sin / (3 - sin):.4f} in triaxial compression), "
          f"a = {a:.4g}, c = a tan φ = {c:.4g}; plane-strain Drucker–Prager η_ps = {eta:.4f}, associated; "
          f"K = {k:.4g}, G = {g:.4g} ({el['path']})")
    print(f"Prandtl–Reissner: q0 = {q0:.4g}, N_q = {nq:.3f}, N_c = {nc:.3f}, q_u = c N_c + q0 N_q = {qu:.4g}")
    b = 0.5  # half width: B = 1
    mech = mechanism(phi, b)
    _, _, x_end, depth = mech
    length, height = 1.5 * x_end, 2.0 * depth
    nx0, nz0 = meshes[0]
    nf = nx0 // 4
    xs0 = graded(nf, b, length, nx0)
    zs0 = -graded(1, b / nf, height, nz0)[::-1]  # the top layer as thick as the footing's elements are wide
    print(f"domain: half width {length / (2 * b):.2f} B, depth {height / (2 * b):.2f} B "
          f"(the mechanism reaches {x_end / (2 * b):.2f} B along the surface and {depth / (2 * b):.2f} B down)")
    runs = []
    for level, (nx, nz) in enumerate(meshes):
        t0 = time.time()
        fe = Footing(bisect(xs0, level), bisect(zs0, level), b, law, k, g, q0)
        # The elastic settlement under q_u from the stiffness of a first, elastic
        # increment (small, from the isotropic state): it sets the increments' size.
        probe = 1e-4 * q0 * b / g
        q1 = fe.step(probe)
        if q1 is None or not q1 > q0:
            refuse(f"mesh {nx}x{nz}: the first (elastic) increment did not converge or gave no load")
        delta_el = probe + (qu - q1) / ((q1 - q0) / probe)
        d, q, plateau, cuts = load(fe, [0.0, probe], [q0, q1], delta_el)
        name = f"{nx}×{nz}"
        h = b / nf / 2 ** level
        runs.append({"fe": fe, "name": name, "d": d, "q": q, "q_lim": float(q[-1]),
                     "err": (q[-1] - qu) / qu, "plateau": plateau, "h": h})
        print(f"mesh {name} ({fe.mesh.t.shape[1]} elements, {fe.basis.N} dofs, h/B = {h / (2 * b):.4f}): "
              f"limit load {q[-1]:.4g} at δ/B = {d[-1] / (2 * b):.4f} ({len(d) - 1} increments, {cuts} halved), "
              f"error {runs[-1]['err']:+.4f}; plateau {'reached' if plateau else 'NOT reached'}; "
              f"{fe.apex_points} points at the apex; {time.time() - t0:.1f} s")
    picture(runs, qu, mech, b, stress_unit(params), out / "footing_plastic.png")
    errs = [abs(r["err"]) for r in runs]
    trend = all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    ratios = ", ".join(f"{e1 / e2:.2f}" for e1, e2 in zip(errs, errs[1:]) if e2 > 0)
    line = f"trend: |error| {' → '.join(f'{e:.4f}' for e in errs)} ({'decreasing' if trend else 'NOT decreasing'})"
    if len(runs) >= 2:
        # Richardson's extrapolation for an error of first order in h (the ratios above):
        # printed, not asserted.
        extra = 2 * runs[-1]["q_lim"] - runs[-2]["q_lim"]
        line += f"; ratios {ratios}; first-order extrapolation {extra:.4g} ({(extra - qu) / qu:+.4f} of q_u)"
    print(line)
    failed = [f"mesh {r['name']}: no plateau" for r in runs if not r["plateau"]]
    if not errs[-1] <= TOL_FINEST:
        failed.append(f"finest mesh error {errs[-1]:.4f} > {TOL_FINEST}")
    if not trend:
        failed.append("error not decreasing with refinement")
    print(f"footing: finest mesh {runs[-1]['name']} within {errs[-1]:.4f} of q_u (tolerance {TOL_FINEST}); "
          f"{time.time() - start:.1f} s in all")
    if failed:
        print("FAILED: " + "; ".join(failed))
        sys.exit(1)
    print("passed")


if __name__ == "__main__":
    main()
