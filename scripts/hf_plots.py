#!/usr/bin/env python3
"""Figures of a hydraulic-fracture run (configs/hydraulic_fracture*.toml) for the docs:
the well's pressure, the crack length against the KGD solution of the run's
`kgd_fit` outcome, and the water's Darcy velocity along the fracture line before and
after the fracture propagates (the report's fig. 3.6).

Usage: scripts/hf_plots.py OUT_DIR PREFIX   (writes PREFIX_pressure_length.png and
PREFIX_velocity.png). Needs h5py and matplotlib (not part of the build or the tests).
"""
import csv, json, os, sys

try:
    import h5py
    import matplotlib
    import numpy as np
except ImportError as e:
    sys.exit(
        f"hf_plots.py: {e.name} is missing; on Debian: "
        "apt-get install -y python3-h5py python3-matplotlib python3-numpy, then run "
        "this script with Debian's /usr/bin/python3 (another python3 first on PATH, "
        "pyenv's say, does not see Debian's packages)"
    )

matplotlib.use("Agg")
import matplotlib.pyplot as plt

if len(sys.argv) != 3:
    sys.exit("usage: scripts/hf_plots.py OUT_DIR PREFIX")
out, prefix = sys.argv[1], sys.argv[2]
rows = list(csv.reader(open(os.path.join(out, "qoi.csv"))))
head, data = rows[0], np.array([[float(x) for x in r] for r in rows[1:]])
col = lambda name: data[:, [h.split(" [")[0] for h in head].index(name)]
t, p, l = col("time"), col("flow.p_bore"), col("solid.crack_length")
summary = json.load(open(os.path.join(out, "summary.json")))
fit = summary["outcomes"]["kgd_fit"]
ref = fit["reference"]

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
a1.plot(t, p / 1e6, "k-")
a1.set_xlabel("time [s]")
a1.set_ylabel("well pressure [MPa]")
bd = summary["outcomes"]["breakdown"]
a1.axhline(bd["peak"] / 1e6, color="grey", lw=0.5)
a1.set_title(f"breakdown {bd['peak'] / 1e6:.1f} MPa at {bd['time']:.2f} s")
tt = np.linspace(max(t[0], 1e-3), t[-1], 200)
a2.loglog(t[l > 0], l[l > 0] * 1e3, "k.", ms=3, label="continua")
a2.loglog(tt, ref["prefactor"] * tt ** ref["exponent"] * 1e3, "b-", label="KGD, toughness-dominated")
w0, w1 = fit["window"]
tw = np.linspace(w0, w1, 50)
a2.loglog(tw, fit["prefactor"] * tw ** fit["value"] * 1e3, "r--",
          label=f"fit: exponent {fit['value']:.3f} on [{w0:.2f}, {w1:.1f}] s")
a2.set_xlabel("time [s]")
a2.set_ylabel("crack half-length [mm]")
a2.legend(fontsize=8)
fig.tight_layout()
fig.savefig(f"{prefix}_pressure_length.png", dpi=110)

f = h5py.File(os.path.join(out, "fields.h5"), "r")
pts = f["/flow/points"][:]
cells = f["/flow/cells/tri3"][:]
centre = pts[cells].mean(axis=1)
recs = sorted(f["/records"].keys())
times = {r: None for r in recs}
window_time = {int(r[0]): r[1] for r in data[:, :2]}
t_b = bd["time"]
before = max((r for r in recs if window_time.get(int(r), 0) < t_b), default=recs[0])
after = recs[-1]
fig, ax = plt.subplots(figsize=(6, 4))
near = np.abs(centre[:, 1]) < 1.0e-3
order = np.argsort(centre[near, 0])
for r, style in ((before, "b-"), (after, "r-")):
    v = f[f"/records/{r}/flow/darcy_velocity"][:]
    speed = np.linalg.norm(v[:, :2], axis=1)[near][order]
    ax.semilogy(centre[near, 0][order] * 1e3, np.maximum(speed, 1e-16), style,
                label=f"t = {window_time[int(r)]:.2f} s")
ax.set_xlabel("x along the fracture line [mm]")
ax.set_ylabel("Darcy velocity [m/s]")
ax.set_title("water velocity along y = 0, before and after propagation")
ax.legend()
fig.tight_layout()
fig.savefig(f"{prefix}_velocity.png", dpi=110)
print(f"wrote {prefix}_pressure_length.png and {prefix}_velocity.png")
