# YADE reference run for grainlaw's periodic triaxial test (issue 4 cross-check).
# STATUS: first draft, not yet validated. Its first run (YADE 2023.02a, Debian) spent
# 4e5 steps in the preparation without meeting maxUnbalanced = 1e-3 (the ratio stayed
# near 0.4; now 0.5), and then crashed (exit 139) while the preparation was being
# inspected over YADE's remote prompt. A second run (maxUnbalanced = 0.5, niced beside
# a build) did not finish within its 50-minute timeout. Next: check that
# PeriTriaxController reaches its goal here (it may need a cell mass or dynCell), print
# its progress, and time the preparation before the test. No YADE figure is quoted yet.
# Run: yade -n -x data/yade/triaxial.py OUT.csv
# Same material as data/scenes/triaxial.toml (first stage): 500 spheres, radii uniform
# in [0.4, 0.6], density 6/pi, linear normal spring kn = 1e5 per pair, ks = 2/7 kn,
# normal dashpot of the mean pair (e = 0.5), frictionless preparation to p = 100, then
# mu = 0.5 and axial compression at strain rate 2e-5/t_c with the lateral stress held.
# ViscElMat combines the two materials' springs in series, so each material gets
# twice the pair value.
import sys, math
from yade import pack, utils

out = sys.argv[1] if len(sys.argv) > 1 else 'yade_triaxial.csv'
kn, ks = 1e5, 2.0 / 7.0 * 1e5
rho = 6.0 / math.pi
m_mean = rho * 4.0 / 3.0 * math.pi * 0.5**3
m_red = 0.5 * m_mean
w0 = math.sqrt(kn / m_red)
eta0 = math.log(2.0) * w0 / math.sqrt(math.pi**2 + math.log(2.0)**2)
cn = 2.0 * eta0 * m_red        # the mean pair's dashpot (grainlaw: per unit mass)
t_c = math.pi / math.sqrt(kn / m_red - eta0**2)

O.periodic = True
mat = O.materials.append(ViscElMat(kn=2 * kn, ks=2 * ks, cn=2 * cn, cs=0.0,
                                   density=rho, frictionAngle=0.0))
sp = pack.SpherePack()
side = (500 * 4.0 / 3.0 * math.pi * 0.5**3 * 1.04 / 0.3) ** (1.0 / 3.0)
sp.makeCloud((0, 0, 0), (side, side, side), rMean=0.5, rRelFuzz=0.2, num=500,
             periodic=True, seed=1)
sp.toSimulation(material=mat)
O.cell.hSize = Matrix3(side, 0, 0, 0, side, 0, 0, 0, side)

O.dt = t_c / 50.0 * (0.4 / 0.5) ** 1.5   # t_c/50 of the lightest pair (r = 0.4)
rate = 2e-5 / t_c
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb()], verletDist=0.05),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom()],
                    [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
                    [Law2_ScGeom_ViscElPhys_Basic()]),
    PeriTriaxController(label='servo', goal=(-100, -100, -100), stressMask=7,
                        maxStrainRate=(1e-3 / t_c,) * 3, maxUnbalanced=0.5,
                        doneHook='O.pause()'),
    NewtonIntegrator(damping=0.2),
]
O.run(2000000, True)
# Friction for the test, on the existing contacts too; no background damping.
mu = 0.5
mat.frictionAngle = math.atan(mu)
for i in O.interactions:
    if i.isReal:
        i.phys.tangensOfFrictionAngle = mu
O.engines[-1].damping = 0.0
h0 = O.cell.hSize[2, 2]
solid = sum(4.0 / 3.0 * math.pi * b.shape.radius**3 for b in O.bodies)
rows = []

def record():
    s = utils.getStress()
    ezz = math.log(O.cell.hSize[2, 2] / h0)
    p = -(s[0, 0] + s[1, 1] + s[2, 2]) / 3.0
    q = abs(s[2, 2] - 0.5 * (s[0, 0] + s[1, 1]))
    rows.append((ezz, s[0, 0], s[1, 1], s[2, 2], p, q, solid / O.cell.volume))

servo.stressMask = 3
servo.goal = (-100, -100, -0.1)
servo.maxStrainRate = (5 * rate, 5 * rate, rate)
servo.maxUnbalanced = 10.0
servo.doneHook = ''
steps = int(0.1 / (rate * O.dt))
for k in range(100):
    O.run(steps // 100, True)
    record()
with open(out, 'w') as f:
    f.write('strain_zz,stress_xx,stress_yy,stress_zz,p,q,phi\n')
    for r in rows:
        f.write(','.join('%.10g' % x for x in r) + '\n')
print('YADE done:', len(rows), 'rows, final q/p', rows[-1][5] / rows[-1][4])
