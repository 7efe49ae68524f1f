#!/usr/bin/env python3
"""Reference vectors for services/estimator/src/ukf.rs, made with an independent UKF.

Runs a damped pendulum with a sensor-bias state through filterpy's UnscentedKalmanFilter
(pinned: filterpy==1.4.5, numpy, scipy) and writes, per scenario, the measurements, the masks
and x, P after every predict and update, to tests/data/ukf_pendulum_<scenario>.txt. Also writes
scipy's chi-square quantiles to tests/data/ukf_chi2_quantiles.txt.

Model: x = [theta (rad), omega (rad/s), b (rad)], theta' = omega,
omega' = -(g/L) sin(theta) - c omega, b' = 0, one RK4 step of dt; z = [theta + b, omega].

filterpy 1.4.5's update() reuses the sigma points that predict() propagated (sigmas_f); this
is the "propagated" mode. The "redrawn" mode is made by replacing sigmas_f with points drawn
from the predicted (x, P) before update(). A partial measurement (mask) is a filterpy update
on the active rows only (hx, R and z cut to those rows); no active row means no update.

Usage: python3 make_ukf_reference.py   (writes next to this script)

File format, whitespace-separated, one record per line, '#' starts a comment:
  sigma julier KAPPA | sigma merwe ALPHA BETA KAPPA
  mode propagated|redrawn
  angles 0|1            (1: theta and z[0] are angles: circular mean, wrapped residual)
  pendulum G L C DT
  x0 3 values; p0 9; q 9; r 4 (row-major)
  step K M0 M1 Z0 Z1  XPRIOR(3) PPRIOR(9)  XPOST(3) PPOST(9)  NIS DOF
"""

import math
import os

import filterpy
import numpy as np
import scipy
from filterpy.kalman import JulierSigmaPoints, MerweScaledSigmaPoints, UnscentedKalmanFilter
from scipy.stats import chi2

HERE = os.path.dirname(os.path.abspath(__file__))
STEPS = 50


def wrap(a):
    r = (a + math.pi) % (2.0 * math.pi) - math.pi
    return r + 2.0 * math.pi if r <= -math.pi else r


def fx_factory(g, length, c):
    def deriv(s):
        return np.array([s[1], -(g / length) * math.sin(s[0]) - c * s[1], 0.0])

    def fx(s, dt):
        k1 = deriv(s)
        k2 = deriv(s + 0.5 * dt * k1)
        k3 = deriv(s + 0.5 * dt * k2)
        k4 = deriv(s + dt * k3)
        return s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    return fx


def mean_fn(flags):
    def mean(sigmas, wm):
        m = np.dot(wm, sigmas)
        for i, is_angle in enumerate(flags):
            if is_angle:
                m[i] = wrap(math.atan2(np.dot(wm, np.sin(sigmas[:, i])), np.dot(wm, np.cos(sigmas[:, i]))))
        return m

    return mean


def residual_fn(flags):
    def residual(a, b):
        d = np.subtract(a, b)
        for i, is_angle in enumerate(flags):
            if is_angle:
                d[i] = wrap(d[i])
        return d

    return residual


def fmt(values):
    return " ".join(repr(float(v)) for v in np.ravel(values))


def scenario(name, points, mode, angles, seed):
    g, length, c, dt = 9.81, 1.0, (0.05 if angles else 0.2), 0.05
    fx = fx_factory(g, length, c)
    x_true = np.array([0.5, 9.0, 0.1]) if angles else np.array([1.0, 0.0, 0.1])
    x0 = np.array([0.4, 8.6, 0.0]) if angles else np.array([0.8, 0.1, 0.0])
    p0 = np.diag([0.1, 0.2, 0.05])
    q = np.diag([1e-5, 1e-4, 1e-6])
    r = np.diag([0.05**2, 0.1**2])
    state_angles = [angles, False, False]
    meas_angles = [angles, False]

    ukf = UnscentedKalmanFilter(
        dim_x=3, dim_z=2, dt=dt, hx=None, fx=fx, points=points,
        x_mean_fn=mean_fn(state_angles) if angles else None,
        residual_x=residual_fn(state_angles) if angles else None,
    )
    ukf.x = x0.copy()
    ukf.P = p0.copy()
    ukf.Q = q.copy()

    rng = np.random.default_rng(seed)
    lines = [
        f"# {name}: filterpy {filterpy.__version__}, numpy {np.__version__}, scipy {scipy.__version__}",
        "sigma " + ("julier " + fmt([points.kappa]) if isinstance(points, JulierSigmaPoints)
                    else "merwe " + fmt([points.alpha, points.beta, points.kappa])),
        "mode " + mode,
        f"angles {int(angles)}",
        "pendulum " + fmt([g, length, c, dt]),
        "x0 " + fmt(x0), "p0 " + fmt(p0), "q " + fmt(q), "r " + fmt(r),
    ]
    for k in range(STEPS):
        x_true = fx(x_true, dt) + rng.normal(0.0, np.sqrt(np.diag(q)))
        z = np.array([x_true[0] + x_true[2], x_true[1]]) + rng.normal(0.0, np.sqrt(np.diag(r)))
        if angles:
            z[0] = wrap(z[0])
        # Partial measurements: omega alone every 4th step, nothing every 7th.
        mask = [False, False] if k % 7 == 6 else ([False, True] if k % 4 == 3 else [True, True])

        ukf.predict()
        if angles:
            ukf.x[0] = wrap(ukf.x[0])
        x_prior, p_prior = ukf.x.copy(), ukf.P.copy()

        rows = [i for i in range(2) if mask[i]]
        nis = 0.0
        if rows:
            if mode == "redrawn":
                ukf.sigmas_f = points.sigma_points(ukf.x, ukf.P)
            flags = [meas_angles[i] for i in rows]

            def hx(s, rows=rows):
                return np.array([s[0] + s[2], s[1]])[rows]

            ukf.z_mean = mean_fn(flags) if angles else None
            ukf.residual_z = residual_fn(flags) if angles else np.subtract
            ukf.update(z[rows], R=r[np.ix_(rows, rows)], hx=hx)
            if angles:
                ukf.x[0] = wrap(ukf.x[0])
            nis = float(ukf.y @ np.linalg.solve(ukf.S, ukf.y))
        lines.append(
            f"step {k} {int(mask[0])} {int(mask[1])} {fmt(z)}  {fmt(x_prior)} {fmt(p_prior)}  "
            f"{fmt(ukf.x)} {fmt(ukf.P)} {fmt([nis])} {len(rows)}"
        )
    with open(os.path.join(HERE, f"ukf_pendulum_{name}.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")


def main():
    assert filterpy.__version__ == "1.4.5", "reference made with filterpy 1.4.5"
    julier = JulierSigmaPoints(3, kappa=1.0)
    merwe = MerweScaledSigmaPoints(3, 0.5, 2.0, 0.1)
    scenario("julier_propagated", julier, "propagated", False, 1)
    scenario("merwe_propagated", merwe, "propagated", False, 2)
    scenario("julier_redrawn", julier, "redrawn", False, 3)
    scenario("merwe_redrawn", merwe, "redrawn", False, 4)
    scenario("julier_angles", julier, "propagated", True, 5)
    scenario("merwe_angles_redrawn", merwe, "redrawn", True, 6)

    lines = [f"# scipy {scipy.__version__} chi2.ppf: chi2 PROBABILITY DOF QUANTILE"]
    for p in (0.9, 0.99, 0.999, 0.9999):
        for dof in range(1, 14):
            lines.append(f"chi2 {p!r} {dof} {float(chi2.ppf(p, dof))!r}")
    with open(os.path.join(HERE, "ukf_chi2_quantiles.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
