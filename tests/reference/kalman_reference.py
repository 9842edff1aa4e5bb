#!/usr/bin/python3
"""Independent steady state of the two-state (angle, gyro bias) Kalman filter,
for tests/kalman_test.cpp.

The model of src/onboard/boram_kalman.h: x = [angle, bias],
x_k+1 = F x_k + [dt, 0]' gyro, F = [[1, -dt], [0, 1]], process noise
diag(q_angle, q_gyro) dt, measurement angle = [1 0] x + noise of variance r.
The prior covariance solves the filter's discrete Riccati equation, the dual
of the control one: solve_discrete_are(F', H', Qd, R) (scipy's Schur-vector
method). The gain is K = P H' / (H P H' + R). Writes
tests/reference/kalman_reference.json. Run with Debian's python3-scipy:
/usr/bin/python3 tests/reference/kalman_reference.py
"""
import json
import os

import numpy as np
from scipy.linalg import solve_discrete_are

cases = [
    # The paper's section 5.3 at its 0.02 s period, and at the logger's 500 Hz.
    {"q_angle": 0.001, "q_gyro": 0.003, "r_angle": 0.3, "dt_s": 0.02},
    {"q_angle": 0.001, "q_gyro": 0.003, "r_angle": 0.3, "dt_s": 0.002},
    # A tuning close to a measured one: small noise, slow bias.
    {"q_angle": 2e-5, "q_gyro": 1e-6, "r_angle": 4e-4, "dt_s": 0.01},
]
out = {"generator": "tests/reference/kalman_reference.py (numpy + scipy)", "cases": []}
for c in cases:
    dt = c["dt_s"]
    F = np.array([[1.0, -dt], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Qd = np.diag([c["q_angle"], c["q_gyro"]]) * dt
    R = np.array([[c["r_angle"]]])
    P = solve_discrete_are(F.T, H.T, Qd, R)  # prior (after predict)
    S = (H @ P @ H.T + R)[0, 0]
    K = (P @ H.T / S)[:, 0]
    Ppost = P - np.outer(K, H @ P)
    poles = np.linalg.eigvals((np.eye(2) - np.outer(K, H)) @ F)
    case = dict(c)
    case.update({"P_prior": P.tolist(), "P_posterior": Ppost.tolist(), "K": K.tolist(),
                 "error_poles": sorted([[p.real, p.imag] for p in poles])})
    out["cases"].append(case)
here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, "kalman_reference.json"), "w") as f:
    json.dump(out, f, indent=1)
    f.write("\n")
print(json.dumps([c["K"] for c in out["cases"]]))
