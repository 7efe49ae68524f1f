#!/usr/bin/env python3
"""Discrete LQR gain that holds the default vehicle (vehicles/r50-hover.toml) in hover.

The filter tests fly the estimator's own model in closed loop (the R-50 hover is open-loop
unstable), like the paper's closed-loop flight test. This script designs the controller the
test flights use and writes it to r50_lqr.json next to itself; the tests read the JSON, so
they never need Python.

Controller state (16): the 13 model states [u v w p q r phi theta psi b1c b1s k1c k1s]
(perturbations from trim, psi as heading error) and the position error in the heading frame
[x_h y_h z_h] (position dynamics at level hover: x_h' = u, y_h' = v, z_h' = w).
Control law, every dt_s: U = U0 - K x. Zero-order hold of the control over dt_s.

Run: python3 make_lqr.py   (numpy, scipy)
"""
import json
import pathlib
import tomllib

import numpy as np
from scipy.linalg import expm, solve_discrete_are

HERE = pathlib.Path(__file__).resolve().parent
VEHICLE = HERE.parents[3] / "vehicles" / "r50-hover.toml"
DT_S = 0.01

vehicle = tomllib.loads(VEHICLE.read_text())
a13 = np.array(vehicle["linear"]["a"], dtype=float)
b13 = np.array(vehicle["linear"]["b"], dtype=float)

n = 16
a = np.zeros((n, n))
a[:13, :13] = a13
a[13, 0] = a[14, 1] = a[15, 2] = 1.0
b = np.zeros((n, 4))
b[:13, :] = b13

# Zero-order-hold discretisation.
m = np.zeros((n + 4, n + 4))
m[:n, :n] = a
m[:n, n:] = b
em = expm(m * DT_S)
ad, bd = em[:n, :n], em[:n, n:]

# Weights: tight attitude and heading, moderate velocity and position, no weight on the
# flapping states (they follow the cyclic), controls in normalized stick units.
q = np.diag([1.0, 1.0, 2.0, 0.2, 0.2, 0.5, 20.0, 20.0, 10.0, 0, 0, 0, 0, 0.5, 0.5, 2.0])
r = np.diag([5.0, 20.0, 20.0, 5.0])
p = solve_discrete_are(ad, bd, q, r)
k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)

closed = np.linalg.eigvals(ad - bd @ k)
radius = max(abs(closed))
assert radius < 1.0, radius
slowest_s = -DT_S / np.log(radius)

out = {
    "source": "make_lqr.py: discrete LQR (scipy solve_discrete_are) on vehicles/r50-hover.toml",
    "dt_s": DT_S,
    "state": ["u", "v", "w", "p", "q", "r", "phi", "theta", "psi",
              "b1c", "b1s", "k1c", "k1s", "x_h", "y_h", "z_h"],
    "spectral_radius": float(radius),
    "slowest_time_constant_s": float(slowest_s),
    "k": [[float(v) for v in row] for row in k],
}
(HERE / "r50_lqr.json").write_text(json.dumps(out, indent=1) + "\n")
print(f"spectral radius {radius:.6f}, slowest time constant {slowest_s:.2f} s")
