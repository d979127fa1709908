# YADE reference run for grainlaw's periodic triaxial test (issue 4 cross-check).
#
# Both codes start from the same prepared state: grainlaw's `prepared.data` of
# data/scenes/triaxial.toml (500 spheres, radii uniform in [0.4, 0.6], frictionless
# preparation to p = 100 in static equilibrium). Preparing in YADE as well would add the
# two codes' preparation protocols to the comparison (and YADE's PeriTriaxController
# preparation did not converge in 4e5 steps here); the test itself is what is compared.
#
# The law: linear normal spring k_n = 1e5 per pair, tangential spring k_t = 2/7 k_n,
# Coulomb mu = 0.5, no dashpots (YADE's FrictMat + Law2_ScGeom_FrictPhys_CundallStrack;
# grainlaw's data/yade/triaxial_undamped.toml, restitution 1). Ip2_FrictMat_FrictMat_FrictPhys
# gives k_n = 2 E1 r1 E2 r2 / (E1 r1 + E2 r2) and k_t = nu k_n: each particle gets its own
# material with E = k_n / r, so that every pair has k_n, and nu = 2/7.
#
# Not ViscElMat: its Law2_ScGeom_ViscElPhys_Basic (YADE 2023.02a) adds the periodic
# image's velocity shift with the wrong sign (relative velocity 1 - 2 "+ shiftVel"), so
# the tangential spring of a contact across the cell boundary grows with the cell's
# velocity gradient times the cell size: two heavy spheres across the boundary under a
# pure stretch got |f_t| = 131 where k_t |L d| t = 9.99 (CundallStrack: exact), and a
# sticking undamped packing gained 327 of elastic energy for 127 of input work. That is
# what made the first comparison (peak q/p 0.70 against grainlaw's 1.17) disagree.
#
# The test: axial (z) compression at the scene's rate, 2e-5 / t_c with t_c and dt read
# from grainlaw's summary.json, the lateral stresses held at -100 by a PI servo on the
# contact stress (utils.getStress), no background damping, to an axial log strain of
# -0.1. Rows every `record_every` steps go to OUT.csv.
#
# Run:  yade -n -x data/yade/triaxial.py PREPARED.data SUMMARY.json OUT.csv [oedometric]
# (data/yade/run.sh runs both codes and compares.)
import sys, math, json
from yade import utils

data_path, summary_path, out = sys.argv[1], sys.argv[2], sys.argv[3]
oedometric = len(sys.argv) > 4 and sys.argv[4] == 'oedometric'
summary = json.load(open(summary_path))
scene = summary['scene']
dt, t_c = summary['dt'], summary['contact_time']
kn = scene['contact']['stiffness']
ks = scene['contact']['tangential_stiffness_ratio'] * kn
mu = scene['contact']['friction']
stage = scene['stage'][0]
rate = stage['rate'] / t_c
strain_end = stage['strain']
sigma_lat = -scene['preparation']['pressure']
r0 = scene['particles']['radius']
assert scene['contact']['restitution'] == 1.0, 'the comparison is without dashpots'

# grainlaw's LAMMPS data file: box, then "id type diameter density x y z".
lines = open(data_path).read().split('\n')
box = {}
atoms = []
section = None
for line in lines:
    w = line.split()
    if not w:
        continue
    if len(w) >= 4 and w[2] == 'xlo':
        box['x'] = float(w[1])
    elif len(w) >= 4 and w[2] == 'ylo':
        box['y'] = float(w[1])
    elif len(w) >= 4 and w[2] == 'zlo':
        box['z'] = float(w[1])
    elif len(w) >= 6 and w[3] == 'xy':
        box['xy'], box['xz'], box['yz'] = map(float, w[:3])
    elif w[0] in ('Atoms', 'Velocities'):
        section = w[0]
    elif section == 'Atoms' and len(w) >= 7:
        atoms.append([float(v) for v in w[2:7]])

O.periodic = True
O.cell.hSize = Matrix3(box['x'], box['xy'], box['xz'],
                       0, box['y'], box['yz'],
                       0, 0, box['z'])
h0 = Matrix3(O.cell.hSize)
solid = 0.0
for d, rho, x, y, z in atoms:
    r = 0.5 * d
    mat = O.materials.append(FrictMat(young=kn / r, poisson=ks / kn, density=rho,
                                      frictionAngle=math.atan(mu)))
    O.bodies.append(utils.sphere((x, y, z), r, material=mat))
    solid += 4.0 / 3.0 * math.pi * r**3

# Modulus for the servo gain: the affine estimate k phi C / (6 pi r), as in grainlaw.
servo = {'integral': [0.0, 0.0], 'modulus': None}
tau = 20.0 * t_c
every = 10


def log_strain(i):
    return math.log(O.cell.hSize[i, i] / h0[i, i])


def control():
    s = utils.getStress()
    if servo['modulus'] is None:
        n = sum(1 for i in O.interactions if i.isReal)
        phi = solid / O.cell.volume
        servo['modulus'] = kn * phi * (2.0 * n / len(O.bodies)) / (6.0 * math.pi * r0)
    m = servo['modulus']
    lat = []
    for k in (0, 1):
        err = s[k, k] - sigma_lat          # > 0: less compressed than the target
        servo['integral'][k] += err * dt * every
        lat.append(-(err / (m * tau) + servo['integral'][k] / (m * tau * tau)))
    if oedometric:
        lat = [0.0, 0.0]
    O.cell.velGrad = Matrix3(lat[0], 0, 0, 0, lat[1], 0, 0, 0, -rate)


rows = []


def record():
    s = utils.getStress()
    p = -(s[0, 0] + s[1, 1] + s[2, 2]) / 3.0
    dev = [s[i, i] + p for i in range(3)]
    q = math.sqrt(1.5 * (sum(v * v for v in dev)
                         + 2 * (s[0, 1]**2 + s[0, 2]**2 + s[1, 2]**2)))
    n = sum(1 for i in O.interactions if i.isReal)
    rows.append((O.iter, O.time, log_strain(0), log_strain(1), log_strain(2),
                 s[0, 0], s[1, 1], s[2, 2], p, q, q / p, solid / O.cell.volume,
                 2.0 * n / len(O.bodies)))
    if len(rows) % 20 == 0:
        print('yade: step %d strain_zz %.4f p %.2f q/p %.4f phi %.4f'
              % (O.iter, rows[-1][4], p, q / p, rows[-1][11]), flush=True)
    if rows[-1][4] <= -strain_end:
        O.pause()


O.dt = dt
steps = int(strain_end / (rate * dt))
record_every = max(1, steps // 400)
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb()], verletDist=0.05 * r0),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom()],
                    [Ip2_FrictMat_FrictMat_FrictPhys()],
                    [Law2_ScGeom_FrictPhys_CundallStrack()]),
    PyRunner(command='control()', iterPeriod=every, initRun=True),
    PyRunner(command='record()', iterPeriod=record_every, initRun=True),
    NewtonIntegrator(damping=0.0),
]
O.run(2 * steps, True)
with open(out, 'w') as f:
    f.write('step,time,strain_xx,strain_yy,strain_zz,stress_xx,stress_yy,stress_zz,'
            'p,q,stress_ratio,phi,coordination\n')
    for r in rows:
        f.write(','.join(repr(v) for v in r) + '\n')
print('yade: wrote %d rows to %s' % (len(rows), out))
