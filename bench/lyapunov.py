"""Figure: the largest Lyapunov exponent of the Genesio–Tesi reference (`tlfm lyapunov`).

Wall time of tlfm_ros.core.chaos.largest_lyapunov on the chaotic preset (the paper's
initial state, 2000 s of trajectory), its numba kernels already loaded (one short call
first); target: under 1 s, so `tlfm lyapunov` stays interactive.
"""
from __future__ import annotations

import time

from bench import common as C

TARGET_S = 1.0


def run(ctx) -> list[dict]:
    from tlfm_ros.core.chaos import largest_lyapunov
    from tlfm_ros.core.reference import PRESETS

    y0 = (0.1, 0.1, 0.002)   # the paper's, below its eq. (45)
    largest_lyapunov(PRESETS["paper"], y0, duration_s=1.0)   # compile or load from the cache
    times, exponent = [], None
    for _ in range(1 if ctx["quick"] else 5):
        t0 = time.perf_counter()
        exponent = largest_lyapunov(PRESETS["chaotic"], y0)
        times.append(time.perf_counter() - t0)
    return [C.entry("lyapunov_wall_s", "s", times, tgt=C.target("<=", TARGET_S),
                    figure="lyapunov",
                    notes=f"largest_lyapunov on the chaotic preset: {exponent:+.4f} 1/s")]
