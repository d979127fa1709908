"""Compares grainlaw's and YADE's periodic triaxial compression from the same prepared
state: peak and residual (mean over the last fifth of the axial strain) stress ratio and
volume fraction. Usage: python3 data/yade/compare.py GRAINLAW_SERIES.csv YADE.csv"""
import csv
import sys


def curves(path, stage_filter):
    rows = [r for r in csv.DictReader(open(path)) if stage_filter(r)]
    z0 = float(rows[0]['strain_zz'])
    e = [z0 - float(r['strain_zz']) for r in rows]
    return e, [float(r['stress_ratio']) for r in rows], [float(r['phi']) for r in rows]


def summary(e, qp, phi):
    k = max(range(len(qp)), key=lambda i: qp[i])
    tail = [i for i in range(len(e)) if e[i] >= 0.8 * e[-1]]
    mean = lambda v: sum(v[i] for i in tail) / len(tail)
    return {'peak q/p': qp[k], 'strain at peak': e[k], 'phi at peak': phi[k],
            'residual q/p': mean(qp), 'residual phi': mean(phi)}


g = summary(*curves(sys.argv[1], lambda r: r['stage'] in ('0', '1')))
y = summary(*curves(sys.argv[2], lambda r: True))
print('| quantity | grainlaw | YADE | difference |')
print('| --- | --- | --- | --- |')
for key in g:
    print('| %s | %.4f | %.4f | %+.1f %% |' % (key, g[key], y[key], 100 * (y[key] / g[key] - 1)))
print()
print('| axial strain | q/p grainlaw | q/p YADE | φ grainlaw | φ YADE |')
print('| --- | --- | --- | --- | --- |')
ge, gq, gf = curves(sys.argv[1], lambda r: r['stage'] in ('0', '1'))
ye, yq, yf = curves(sys.argv[2], lambda r: True)
at = lambda e, v, x: v[min(range(len(e)), key=lambda i: abs(e[i] - x))]
for x in (0.005, 0.01, 0.02, 0.04, 0.06, 0.08, 0.1):
    print('| %.3f | %.4f | %.4f | %.4f | %.4f |' % (x, at(ge, gq, x), at(ye, yq, x), at(ge, gf, x), at(ye, yf, x)))
