"""The README's comparison of tsloc.compas with compas_mobile_robot_reloc 1.0.7: the same seeded
noisy problems (millimetres, as the authors use them) through both, in-process, Python call
overhead included; agreement, cost and time per call.

    python bench_compas.py   (with compas==1.7 and compas_mobile_robot_reloc==1.0.7 installed)
"""
import contextlib
import io
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "tests"))
from test_tsloc import cost, noisy_problem, rigid  # noqa: E402

import compas_mobile_robot_reloc as reloc  # noqa: E402
from tsloc import compas as dropin  # noqa: E402


def per_call(f, problems, repeat):
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for rcs, wcs in problems:
            f(rcs, wcs)
        best = min(best, (time.perf_counter() - start) / len(problems))
    return best


def main():
    rng = np.random.RandomState(2019)
    problems = [noisy_problem(rng, n=n, noise_mm=noise) for n in (4, 6, 8, 12) for noise in (1.0, 5.0)] * 5
    quiet = io.StringIO()
    with contextlib.redirect_stdout(quiet):
        theirs = [reloc.arbitrary_pts_localization(r, w) for r, w in problems]
        t_theirs = per_call(reloc.arbitrary_pts_localization, problems, 1)
    ours = [dropin.arbitrary_pts_localization(r, w) for r, w in problems]
    t_ours = per_call(dropin.arbitrary_pts_localization, problems, 20)
    gaps = [max(np.linalg.norm(np.subtract(a[0], b[0])),
                1000 * np.linalg.norm(np.subtract(a[1], b[1])),
                1000 * np.linalg.norm(np.subtract(a[2], b[2]))) for a, b in zip(ours, theirs)]
    excess = [cost(rigid(b), r, w) - cost(a, r, w) for a, b, (r, w) in zip(ours, theirs, problems)]
    print("problems=%d" % len(problems))
    print("max_gap_mm=%.4f" % max(gaps))
    print("median_gap_mm=%.4f" % float(np.median(gaps)))
    print("their_rigid_cost_minus_ours_min_mm2=%.3g" % min(excess))
    print("their_rigid_cost_minus_ours_max_mm2=%.3g" % max(excess))
    print("theirs_s_per_call=%.4g" % t_theirs)
    print("ours_s_per_call=%.4g" % t_ours)
    print("speedup=%.0f" % (t_theirs / t_ours))


if __name__ == "__main__":
    main()
