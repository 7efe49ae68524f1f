#!/usr/bin/env python3
"""One UKF predict + update of filterpy 1.4.5 at the wind filter's size, in the configuration
of the `ukf_engine` criterion bench (services/estimator/benches/ukf_engine.rs): n = 16 states,
m = 13 rows, Julier's set with kappa = 1, state 8 and row 8 angles (circular mean, wrapped
residual), the model x <- x - dt 0.1 sin(x), the first 13 states observed, P0 = 0.1 I,
Q = 1e-4 I, R = 1e-2 I, z = 0.01, dt = 0.01.

Prints the median time of one step over REPEATS runs of STEPS steps, in microseconds, as
`filterpy_step_us <median>`.

Usage: filterpy_step.py [STEPS] [REPEATS]
"""

import math
import statistics
import sys
import time

import numpy as np
from filterpy.kalman import JulierSigmaPoints, UnscentedKalmanFilter

N, M, ANGLE = 16, 13, 8


def wrap(a):
    r = (a + math.pi) % (2.0 * math.pi) - math.pi
    return r + 2.0 * math.pi if r <= -math.pi else r


def fx(x, dt):
    return x - dt * 0.1 * np.sin(x)


def hx(x):
    return x[:M].copy()


def mean_with_angle(sigmas, wm):
    mean = np.dot(wm, sigmas)
    s = np.dot(wm, np.sin(sigmas[:, ANGLE]))
    c = np.dot(wm, np.cos(sigmas[:, ANGLE]))
    mean[ANGLE] = wrap(math.atan2(s, c))
    return mean


def residual(a, b):
    d = a - b
    d[ANGLE] = wrap(d[ANGLE])
    return d


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    points = JulierSigmaPoints(N, kappa=1.0)
    ukf = UnscentedKalmanFilter(
        dim_x=N, dim_z=M, dt=0.01, hx=hx, fx=fx, points=points,
        x_mean_fn=mean_with_angle, z_mean_fn=mean_with_angle,
        residual_x=residual, residual_z=residual,
    )
    ukf.x = np.zeros(N)
    ukf.P = np.eye(N) * 0.1
    ukf.Q = np.eye(N) * 1e-4
    ukf.R = np.eye(M) * 1e-2
    z = np.full(M, 0.01)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            ukf.predict(dt=0.01)
            ukf.update(z)
        times.append((time.perf_counter() - start) / steps * 1e6)
    assert np.all(np.isfinite(ukf.x)) and np.all(np.isfinite(ukf.P))
    print(f"filterpy_step_us {statistics.median(times):.2f}")


if __name__ == "__main__":
    main()
