#!/usr/bin/python3
"""Independent solution of the paper's balancing model, for tests/gains_cli_test.cpp.

Derives A and B of eq. 20 by solving eqs. 18-19 as a linear system (numpy),
discretises with scipy.signal.cont2discrete (zero-order hold), solves the DARE
with scipy.linalg.solve_discrete_are (a Schur-vector method, unlike boram's
doubling), computes the margins of the loop broken at the plant input by
root finding on the closed loop's spectral radius (gain margins) and on
|L(e^jw)| - 1 (phase and delay margins) with scipy.optimize.brentq, unlike
boram's sweep of L over frequency, and writes tests/reference/paper_gains.json.
Run with Debian's
python3-scipy:  /usr/bin/python3 tests/reference/paper_gains.py
"""
import json
import os

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.optimize import brentq
from scipy.signal import cont2discrete

# datasets/boram-paper/robot.toml (the paper's Tables 2, 3 and 8).
M, I, l = 0.462, 0.002, 0.06
m, r = 0.0295, 0.041
K, R, J = 0.4199, 119.1, 0.00053
g = 9.81
ts, q, rr = 0.02, [100.0, 100.0, 1.0, 1.0], 1.0

# Eq. 18: (R/K)(J/r + r m + r M/2) x'' + (R r M l/(2K)) th'' + (K/r) x' - K th' = v
# Eq. 19: (I + r M l + M l^2) th'' + 2 (J/r + r m + (r M + l M)/2) x'' - M g l th = 0
# Write E [x'', th'']^T = F [x, th, x', th']^T + G v and solve.
E = np.array([[R / K * (J / r + r * m + r * M / 2), R * r * M * l / (2 * K)],
              [2 * (J / r + r * m + (r * M + l * M) / 2), I + r * M * l + M * l**2]])
F = np.array([[0.0, 0.0, -K / r, K],
              [0.0, M * g * l, 0.0, 0.0]])
G = np.array([[1.0], [0.0]])
A = np.zeros((4, 4))
A[0, 2] = A[1, 3] = 1.0
A[2:, :] = np.linalg.solve(E, F)
B = np.zeros((4, 1))
B[2:, :] = np.linalg.solve(E, G)

Ad, Bd, _, _, _ = cont2discrete((A, B, np.eye(4), np.zeros((4, 1))), ts, method="zoh")
Q = np.diag(q)
Rm = np.array([[rr]])
P = solve_discrete_are(Ad, Bd, Q, Rm)
Kd = np.linalg.solve(Rm + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
C = np.array([[1.0, 0, 0, 0]])
Nbar = 1.0 / (C @ np.linalg.solve(np.eye(4) - Ad + Bd @ Kd, Bd))[0, 0]
poles = np.linalg.eigvals(Ad - Bd @ Kd)


# Gain margins: the factors k nearest 1 where Ad - k Bd K has a pole on the
# unit circle, bracketed on a fine logarithmic scan of k.
def radius(k):
    return max(abs(np.linalg.eigvals(Ad - k * Bd @ Kd))) - 1.0


ks = np.logspace(-3, 3, 6001)
rs = [radius(k) for k in ks]
crossings = [brentq(radius, ks[i], ks[i + 1], xtol=1e-14)
             for i in range(len(ks) - 1) if (rs[i] < 0) != (rs[i + 1] < 0)]
gm_lower = max([k for k in crossings if k < 1], default=0.0)
gm_upper = min([k for k in crossings if k > 1])


# Phase and delay margins at the gain crossovers |L(e^jw Ts)| = 1.
def loop(w):
    z = np.exp(1j * w * ts)
    return (Kd @ np.linalg.solve(z * np.eye(4) - Ad, Bd))[0, 0]


ws = np.logspace(-4, np.log10(np.pi / ts), 20001)
mags = [abs(loop(w)) - 1.0 for w in ws]
pms, dms = [], []
for i in range(len(ws) - 1):
    if (mags[i] < 0) != (mags[i + 1] < 0):
        wc = brentq(lambda w: abs(loop(w)) - 1.0, ws[i], ws[i + 1], xtol=1e-14)
        pm = np.degrees(np.angle(-loop(wc)))  # 180 deg + arg L, in (-180, 180]
        pms.append(pm)
        dms.append(np.radians(pm % 360.0) / wc)
margins = {"gain_margin_lower": gm_lower, "gain_margin_upper": gm_upper,
           "phase_margin_deg": min(pms, key=abs), "delay_margin_s": min(dms)}

out = {
    "generator": "tests/reference/paper_gains.py (numpy + scipy)",
    "ts_s": ts, "q": q, "r": rr,
    "A": A.tolist(), "B": B[:, 0].tolist(), "Ad": Ad.tolist(), "Bd": Bd[:, 0].tolist(),
    "K": Kd[0].tolist(), "Nbar": Nbar, "P": P.tolist(),
    "closed_loop_poles": sorted([[p.real, p.imag] for p in poles]),
    "margins": margins,
}
here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, "paper_gains.json"), "w") as f:
    json.dump(out, f, indent=1)
    f.write("\n")
print(json.dumps({"K": out["K"], "Nbar": Nbar, "margins": margins}))
