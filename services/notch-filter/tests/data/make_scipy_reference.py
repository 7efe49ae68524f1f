#!/usr/bin/env python3
"""Reference vectors for the notch-filter tests, from scipy (an independent implementation).

Writes scipy_reference.json next to this script:
- "input": 500 samples (tones at the notch centres, broadband noise, an offset);
- "sections": single sections, each with its design parameters, scipy's (b, a) and
  lfilter(b, a, input) from zero state:
    notch      -> scipy.signal.iirnotch(centre_hz, q, fs)
    depth      -> a finite-depth notch: the analog prototype
                  (s^2 + g*B*s + W0^2) / (s^2 + B*s + W0^2), W0 and the -3 dB edges
                  prewarped, through scipy.signal.bilinear
    lowpass    -> scipy.signal.butter(2, cutoff_hz, fs=fs)
- "cascades": a list of sections run as one filter, sosfilt with the initial state
  sosfilt_zi(sos) * input[0] (steady state at the first sample, as the Rust filter
  starts).

Run: python3 -m pip install numpy scipy && python3 make_scipy_reference.py
"""

import json
import math
import pathlib

import numpy as np
import scipy
from scipy import signal

N = 500
OUT = pathlib.Path(__file__).with_name("scipy_reference.json")


def make_input():
    rng = np.random.default_rng(20260611)
    n = np.arange(N)
    t = n / 200.0  # the tones are defined per sample index, whatever fs a case uses
    x = (
        0.3
        + 1.0 * np.sin(2 * math.pi * 14.17 * t + 0.3)
        + 0.5 * np.sin(2 * math.pi * 28.33 * t + 1.1)
        + 0.2 * np.sin(2 * math.pi * 77.9 * t + 2.0)
        + 0.1 * rng.standard_normal(N)
    )
    return x


def notch(fs, centre_hz, q):
    b, a = signal.iirnotch(centre_hz, q, fs=fs)
    return {"kind": "notch", "fs": fs, "centre_hz": centre_hz, "q": q}, b, a


def depth_notch(fs, centre_hz, bandwidth_hz, depth_db):
    g = 10.0 ** (depth_db / 20.0)
    k = 2.0 * fs  # bilinear s = 2 fs (z - 1) / (z + 1), as scipy.signal.bilinear
    w0 = k * math.tan(math.pi * centre_hz / fs)
    # Both -3 dB edges prewarped: tan(pi BW / fs) = B k / (k^2 + W0^2).
    bw = math.tan(math.pi * bandwidth_hz / fs) * (k * k + w0 * w0) / k
    b, a = signal.bilinear([1.0, g * bw, w0 * w0], [1.0, bw, w0 * w0], fs=fs)
    b, a = b / a[0], a / a[0]
    return (
        {
            "kind": "depth",
            "fs": fs,
            "centre_hz": centre_hz,
            "bandwidth_hz": bandwidth_hz,
            "depth_db": depth_db,
        },
        b,
        a,
    )


def lowpass(fs, cutoff_hz):
    b, a = signal.butter(2, cutoff_hz, fs=fs)
    return {"kind": "lowpass", "fs": fs, "cutoff_hz": cutoff_hz}, b, a


def section_entry(params, b, a, x):
    y = signal.lfilter(b, a, x)
    return dict(params, b=list(map(float, b)), a=list(map(float, a)), output=list(map(float, y)))


def main():
    x = make_input()
    sections = [
        notch(200.0, 14.17, 4.0),
        notch(200.0, 28.33, 2.0),
        notch(200.0, 77.9, 8.0),
        notch(400.0, 14.17, 4.0),
        notch(400.0, 55.0, 3.0),
        notch(400.0, 150.0, 10.0),
        depth_notch(200.0, 14.17, 3.5, -40.0),
        depth_notch(400.0, 28.33, 7.0, -20.0),
        lowpass(200.0, 40.0),
        lowpass(400.0, 120.0),
    ]
    cascades = []
    for fs, parts in [
        (200.0, [notch(200.0, 14.17, 4.0), notch(200.0, 28.33, 4.0), notch(200.0, 77.9, 4.0)]),
        (
            400.0,
            [
                notch(400.0, 14.17, 3.0),
                notch(400.0, 28.33, 5.0),
                notch(400.0, 77.9, 4.0),
                lowpass(400.0, 90.0),
            ],
        ),
    ]:
        sos = np.array([np.concatenate([b, a]) for _, b, a in parts])
        y, _ = signal.sosfilt(sos, x, zi=signal.sosfilt_zi(sos) * x[0])
        cascades.append(
            {
                "fs": fs,
                "sections": [section_entry(p, b, a, x) for p, b, a in parts],
                "output": list(map(float, y)),
            }
        )
    doc = {
        "generator": "make_scipy_reference.py",
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "input": list(map(float, x)),
        "sections": [section_entry(p, b, a, x) for p, b, a in sections],
        "cascades": cascades,
    }
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT.name}: {len(sections)} sections, {len(cascades)} cascades, {N} samples")


if __name__ == "__main__":
    main()
