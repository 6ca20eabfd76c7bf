#!/usr/bin/env python3
"""Crack length of a hydraulic-fracture run (qoi.csv) against the toughness-dominated
KGD solution, and a power-law fit of it.

Usage: scripts/hf_kgd_fit.py OUT_DIR [--E 3.0e10 --nu 0.25 --KIc 1.3e6 --Q 1.0e-7
       --a 5e-3 --tmin T --tmax T]

KGD, zero viscosity (Detournay's K-vertex): uniform net pressure p in a crack of
half-length l, w(x) = (4p/E') sqrt(l^2 - x^2), volume V = 2 pi p l^2 / E', K_I = p
sqrt(pi l) = K_IC, so V = 2 sqrt(pi) K_IC l^(3/2) / E' and with V = Q0 t
    l = (E' Q0 t / (2 sqrt(pi) K_IC))^(2/3) = 0.9324 (E' Q0 t / K')^(2/3),
K' = 4 sqrt(2/pi) K_IC.  l is measured from the well's axis: crack_length (from the
wall) + a.
"""
import argparse, csv, json, math, os, sys

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--E", type=float, default=3.0e10)
ap.add_argument("--nu", type=float, default=0.25)
ap.add_argument("--KIc", type=float, default=1.3e6)
ap.add_argument("--Q", type=float, default=1.0e-7, help="whole-well rate, m^2/s")
ap.add_argument("--a", type=float, default=5e-3)
ap.add_argument("--tmin", type=float, default=None)
ap.add_argument("--tmax", type=float, default=None)
ap.add_argument("--every", type=int, default=1)
args = ap.parse_args()

rows = list(csv.reader(open(os.path.join(args.out, "qoi.csv"))))
head = rows[0]
col = {h: i for i, h in enumerate(head)}
def c(name):
    k = [h for h in head if h.startswith(name)]
    return [float(r[col[k[0]]]) for r in rows[1:]]
t = c("time"); L = c("solid.crack_length"); p = c("flow.p_bore")
Ep = args.E / (1 - args.nu ** 2)
Kp = 4 * math.sqrt(2 / math.pi) * args.KIc
def kgd(tt):
    return 0.9324 * (Ep * args.Q * tt / Kp) ** (2 / 3)
ib = max(range(len(p)), key=lambda k: p[k] if t[k] < (args.tmax or 1e9) else -1)
# first peak: first k where p drops by > 5 % after it
peak = None
for k in range(1, len(p)):
    if peak is None or p[k] > p[peak]:
        peak = k
    if p[k] < 0.95 * p[peak]:
        break
print(f"breakdown: {p[peak]/1e6:.2f} MPa at t = {t[peak]:.3f} s; min after: "
      f"{min(p[peak:])/1e6:.2f} MPa; final p {p[-1]/1e6:.2f} MPa")
tmin = args.tmin if args.tmin is not None else t[peak]
tmax = args.tmax if args.tmax is not None else t[-1]
sel = [k for k in range(len(t)) if tmin <= t[k] <= tmax and L[k] > 0]
print(f"{'t [s]':>8} {'l [mm]':>8} {'l_KGD':>8} {'err%':>7} {'p [MPa]':>8}")
for k in sel[:: args.every]:
    lk = L[k] + args.a
    print(f"{t[k]:8.3f} {lk*1e3:8.2f} {kgd(t[k])*1e3:8.2f} {100*(lk/kgd(t[k])-1):7.1f} {p[k]/1e6:8.2f}")
def fit(xs, ys):
    n = len(xs); mx = sum(xs)/n; my = sum(ys)/n
    sxx = sum((x-mx)**2 for x in xs); sxy = sum((x-mx)*(y-my) for x, y in zip(xs, ys))
    b = sxy/sxx; a = my - b*mx
    res = [y - a - b*x for x, y in zip(xs, ys)]
    s = math.sqrt(sum(r*r for r in res)/max(n-2, 1)/sxx)
    return b, a, s
xs = [math.log(t[k]) for k in sel]; ys = [math.log(L[k] + args.a) for k in sel]
b, a, s = fit(xs, ys)
print(f"fit l = C t^n over t in [{t[sel[0]]:.3f}, {t[sel[-1]]:.3f}] s "
      f"(ratio {t[sel[-1]]/t[sel[0]]:.1f}), {len(sel)} points: n = {b:.4f} +- {s:.4f}, "
      f"C = {math.exp(a)*1e3:.3f} mm/s^n")
errs = [abs((L[k] + args.a)/kgd(t[k]) - 1) for k in sel]
print(f"KGD: l = 0.9324 (E' Q0 t / K')^(2/3), E' = {Ep:.4g}, K' = {Kp:.4g}, "
      f"l(1 s) = {kgd(1.0)*1e3:.3f} mm; max |err| over the window {100*max(errs):.1f} %, "
      f"mean {100*sum(errs)/len(errs):.1f} %")
