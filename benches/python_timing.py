#!/usr/bin/env python3
"""Time insbench.fos on one paper segment next to PyWavelets' wavedec on the same segment.

Run from the repository root in a venv with insbench and pywavelets installed:
    python benches/python_timing.py
One segment: N = 1125 samples at 75 Hz (15 s), the paper's Table-2 FOS
parameters of scenarios/paper-120s.toml (band and synthesis [0, 0.6] Hz,
R = 8, MAXFTA 6, 4 % acceptance, white-noise test, 2 iterative passes).
The two are timed interleaved, round by round, in one process; the best
round of each is reported (time per call).
"""

import sys
import timeit

import numpy as np
import pywt

import insbench

FS, N = 75.0, 1125
TABLE2 = dict(band_hz=[0.0, 0.6], resolution=8, outside_band=True, constant="first", max_terms=6,
              white_noise_test=True, acceptance_fraction=0.04, synthesis_hz=[0.0, 0.6], iterative_passes=2)

rng = np.random.default_rng(2012)
t = np.arange(N) / FS
y = 0.3 * np.sin(2 * np.pi * 0.05 * t + 0.4) + 0.1 * np.cos(2 * np.pi * 0.3 * t) + 0.2 * rng.standard_normal(N)

cases = {
    "insbench.fos (Table 2)": lambda: insbench.fos(y, FS, **TABLE2),
    "insbench.fos (Table 2, greedy only)": lambda: insbench.fos(y, FS, **dict(TABLE2, iterative_passes=0)),
    "insbench.wden db3 L6 rigrsure soft": lambda: insbench.wden(y),
    "pywt.wavedec db3 L6": lambda: pywt.wavedec(y, "db3", mode="symmetric", level=6),
    "pywt.wavedec+waverec db3 L6": lambda: pywt.waverec(pywt.wavedec(y, "db3", mode="symmetric", level=6), "db3"),
}
timers = {k: timeit.Timer(f) for k, f in cases.items()}
numbers = {k: max(1, tm.autorange()[0]) for k, tm in timers.items()}
best = {k: float("inf") for k in cases}
for _ in range(7):  # interleaved rounds
    for k, tm in timers.items():
        best[k] = min(best[k], tm.timeit(numbers[k]) / numbers[k])

print(f"python {sys.version.split()[0]}, numpy {np.__version__}, pywavelets {pywt.__version__}, "
      f"insbench {insbench.__version__}; N = {N} at {FS} Hz, best of 7 interleaved rounds")
for k, b in best.items():
    print(f"{k:36s} {b * 1e6:10.1f} us/call")
