"""The tsloc Python package: the same schemas as the command line, errors as exceptions, and the
drop-in for compas_mobile_robot_reloc run side by side with the authors' package.

The command-line comparisons need the ``tsloc`` binary: ``TSLOC_BIN`` names it (``.ci/run``
sets it), else ``target/debug/tsloc`` of the repository is used when it exists.
"""

import json
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest

import tsloc
from tsloc import compas as dropin

ROOT = pathlib.Path(__file__).resolve().parents[3]


def tsloc_bin():
    path = os.environ.get("TSLOC_BIN") or str(ROOT / "target" / "debug" / "tsloc")
    if not os.path.exists(path):
        pytest.skip("no tsloc binary to compare with (set TSLOC_BIN)")
    return path


def cli(*args):
    out = subprocess.run([tsloc_bin(), *args], capture_output=True, text=True)
    return out


# The schemas: one definition serves the command line and the package.


def test_solve_gives_what_tsloc_solve_gives():
    path = ROOT / "examples" / "solve" / "paper-design-facing.json"
    problem = json.loads(path.read_text())
    ours = tsloc.solve(problem)
    theirs = json.loads(cli("solve", str(path)).stdout)
    assert ours == theirs
    assert ours["ok"] and ours["global_test_passed"]


def test_every_line_of_the_batch_matches_the_command_line():
    path = ROOT / "examples" / "solve" / "batch.jsonl"
    lines = [l for l in path.read_text().splitlines() if l.strip()]
    theirs = [json.loads(l) for l in cli("solve", str(path)).stdout.splitlines()]
    assert len(theirs) == len(lines)
    for i, (line, expected) in enumerate(zip(lines, theirs)):
        if expected["ok"]:
            assert tsloc.solve(json.loads(line)) == expected
        else:
            with pytest.raises(tsloc.ProblemError) as e:
                tsloc.solve(json.loads(line))
            assert e.value.kind == expected["kind"]


def test_plan_gives_what_tsloc_plan_json_gives():
    path = ROOT / "examples" / "plan" / "open-site-facing.json"
    ours = tsloc.plan(json.loads(path.read_text()))
    theirs = json.loads(cli("plan", str(path), "--json").stdout)
    assert ours == theirs
    assert len(ours["points"]) >= 3


def test_read_gsi_gives_what_tsloc_gsi_json_gives():
    path = ROOT / "fixtures" / "real" / "gsi" / "geoeasy-network.gsi"
    ours = tsloc.read_gsi(path)
    theirs = [json.loads(l) for l in cli("gsi", str(path), "--json").stdout.splitlines()]
    assert ours == theirs
    assert len(ours) > 40 and all("words" in r for r in ours)


def test_solve_arrays_returns_numpy_and_agrees_with_solve():
    path = ROOT / "examples" / "solve" / "paper-design-facing.json"
    problem = json.loads(path.read_text())
    robot = np.array([p["robot"] for p in problem["points"]])
    polar = np.array([[p["polar"]["hz"], p["polar"]["v"], p["polar"]["sd"]] for p in problem["points"]])
    r = tsloc.solve_arrays(robot, polar=polar, instrument=problem["instrument"],
                           method=problem["method"], point_sigma_mm=problem["point_sigma_mm"],
                           targets=problem.get("targets"))
    expected = tsloc.solve(problem)
    assert isinstance(r["rotation"], np.ndarray) and r["rotation"].shape == (3, 3)
    assert r["covariance"].shape == (6, 6) and r["residuals"].shape == robot.shape
    np.testing.assert_allclose(r["translation"], expected["translation"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["covariance"], expected["covariance"], rtol=1e-12, atol=0)
    # The rotation is proper.
    assert abs(np.linalg.det(r["rotation"]) - 1.0) < 1e-12


# Errors: exceptions that name the field and the point, never a crash.


def test_errors_name_the_field_and_the_point():
    good = {"robot": [0.0, 0.0, 0.0], "polar": {"hz": 0.1, "v": 1.5, "sd": 5.0}}
    cases = [
        ({"instrument": "pos150", "points": [{"robot": [0, 0, 0]}]}, "points[0]", 0),
        ({"instrument": "pos150", "points": [good, {"robot": [1, 0, 0], "polar": {"hz": 0.1, "v": 1.5, "sd": -1.0}},
                                               good]}, "points[1]", 1),
        ({"instrument": "nope", "points": []}, "instrument", None),
        ({"instrument": "pos150", "method": "magic", "points": []}, "method", None),
        ({"instrument": "pos150", "points": [], "bogus": 1}, "bogus", None),
    ]
    for problem, field, point in cases:
        with pytest.raises(tsloc.ProblemError) as e:
            tsloc.solve(problem)
        assert isinstance(e.value, ValueError)
        assert e.value.field == field, (problem, e.value, e.value.field)
        assert e.value.point == point, (problem, e.value, e.value.point)
        assert e.value.kind in ("invalid-input", "degenerate")


def test_hostile_input_raises_and_never_crashes():
    nested = {"instrument": "pos150", "points": []}
    deep = nested
    for _ in range(10000):
        deep["x"] = {}
        deep = deep["x"]
    hostile = [
        nested,
        {"instrument": "pos150", "points": [{"robot": [float("nan"), 0, 0], "station": [1, 2, 3]}]},
        {"instrument": "pos150", "points": [{"robot": [1e308, 1e308, 1e308], "station": [1, 2, 3]}] * 3},
        {"instrument": "pos150", "points": "not a list"},
        {"instrument": "pos150", "points": [{"robot": "\u0000", "station": [1, 2, 3]}]},
        "not a dict",
    ]
    for problem in hostile:
        with pytest.raises(ValueError):
            tsloc.solve(problem)
    with pytest.raises(ValueError):
        tsloc.plan({"station": [0, 0], "instrument": "pos150", "targets": []})
    with pytest.raises(OSError):
        tsloc.read_gsi("/nonexistent/file.gsi")
    with pytest.raises(ValueError):
        dropin.arbitrary_pts_localization([[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError):
        dropin.arbitrary_pts_localization([[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                                          [[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(ValueError):
        dropin.three_pts_localization([[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                                      [[0, 0, 0], [1, 0, 0], [2, 0, 0]])


# The drop-in, side by side with the authors' package.


def noisy_problem(rng, n, noise_mm):
    """A robot base pose in a WCS in millimetres, as the authors use it: n points in the arm's
    reach (RCS), their WCS coordinates with noise_mm of noise per axis."""
    yaw = rng.uniform(-math.pi, math.pi)
    c, s = math.cos(yaw), math.sin(yaw)
    tilt = rng.normal(0, 0.01, 2)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(tilt[0]), -math.sin(tilt[0])], [0, math.sin(tilt[0]), math.cos(tilt[0])]])
    r = rz @ rx
    t = rng.uniform(-20000, 20000, 3)
    rcs = rng.uniform([-2500, -2500, 200], [2500, 2500, 2000], (n, 3))
    wcs = rcs @ r.T + t + rng.normal(0, noise_mm, (n, 3))
    return rcs.tolist(), wcs.tolist()


def cost(frame, rcs, wcs):
    o, x, y = (np.array(v) for v in frame)
    z = np.cross(x, y)
    return sum(float(np.sum((o + p[0] * x + p[1] * y + p[2] * z - np.array(m)) ** 2))
               for p, m in zip(rcs, wcs))


def rigid(frame):
    """The frame with its axes replaced by the nearest orthonormal pair (SVD)."""
    o, x, y = (np.array(v, dtype=float) for v in frame)
    m = np.column_stack([x, y, np.cross(x, y)])
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    return [o.tolist(), r[:, 0].tolist(), r[:, 1].tolist()]


def test_arbitrary_points_agree_with_the_authors_package_and_never_cost_more(capfd):
    reloc = pytest.importorskip("compas_mobile_robot_reloc")
    rng = np.random.RandomState(7)
    worst_mm = 0.0
    for trial in range(40):
        rcs, wcs = noisy_problem(rng, n=3 + trial % 10, noise_mm=[1.0, 3.0, 10.0][trial % 3])
        ours = dropin.arbitrary_pts_localization(rcs, wcs)
        theirs = reloc.arbitrary_pts_localization(rcs, wcs)
        # Same shape of answer: [origin, x_axis, y_axis], unit orthogonal axes.
        assert [len(v) for v in ours] == [3, 3, 3]
        assert abs(np.dot(ours[1], ours[2])) < 1e-12
        assert abs(np.linalg.norm(ours[1]) - 1) < 1e-12 and abs(np.linalg.norm(ours[2]) - 1) < 1e-12
        # Within 0.5 mm: the origins, and the axes' ends a metre out.
        gap = max(np.linalg.norm(np.subtract(ours[0], theirs[0])),
                  1000 * np.linalg.norm(np.subtract(ours[1], theirs[1])),
                  1000 * np.linalg.norm(np.subtract(ours[2], theirs[2])))
        worst_mm = max(worst_mm, gap)
        assert gap < 0.5, (trial, gap)
        # Never a higher cost than theirs as a rigid motion: SLSQP meets |x| = |y| = 1 and
        # x·y = 0 only to its tolerance, and the slack can buy a cost a few 1e-9 lower than any
        # rigid motion has, so theirs is scored with its axes made orthonormal.
        assert cost(ours, rcs, wcs) <= cost(rigid(theirs), rcs, wcs) * (1 + 1e-12)
    capfd.readouterr()
    print("worst gap to the authors' answer: %.4f mm" % worst_mm)


def test_three_points_agree_with_the_authors_package_and_return_a_frame():
    reloc = pytest.importorskip("compas_mobile_robot_reloc")
    from compas.geometry import Frame

    rng = np.random.RandomState(11)
    for _ in range(20):
        rcs, wcs = noisy_problem(rng, n=3, noise_mm=2.0)
        ours = dropin.three_pts_localization(rcs, wcs)
        theirs = reloc.three_pts_localization(rcs, wcs)
        assert isinstance(ours, Frame)
        for a, b in ((ours.point, theirs.point), (ours.xaxis, theirs.xaxis), (ours.yaxis, theirs.yaxis)):
            np.testing.assert_allclose(list(a), list(b), rtol=0, atol=1e-6)
        # A Frame is accepted in place of three points, as by the original.
        frame_rcs = Frame.from_points(*rcs)
        again = dropin.three_pts_localization(frame_rcs, wcs)
        np.testing.assert_allclose(list(again.point), list(ours.point), rtol=0, atol=1e-6)


def test_the_covariances_are_honest_in_a_monte_carlo():
    rng = np.random.RandomState(3)
    rcs, exact = noisy_problem(rng, n=6, noise_mm=0.0)
    sigma = 2.0
    base = dropin.arbitrary_pts_localization_with_covariance(rcs, exact, sigma=sigma, unit_m=0.001)
    plain = dropin.arbitrary_pts_localization(rcs, exact)
    np.testing.assert_allclose(base["frame"][0], plain[0], rtol=0, atol=1e-6)
    cov = np.array(base["covariance"])
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)
    origins, nees = [], []
    inv = np.linalg.inv(cov[3:, 3:])
    for _ in range(400):
        noisy = (np.array(exact) + rng.normal(0, sigma, (6, 3))).tolist()
        o = np.array(dropin.arbitrary_pts_localization(rcs, noisy)[0])
        d = o - np.array(plain[0])
        origins.append(d)
        nees.append(d @ inv @ d)
    # The translation's spread is what the covariance says (NEES ≈ 3 for three axes).
    assert 2.6 < np.mean(nees) < 3.4, np.mean(nees)
    r = dropin.arbitrary_pts_localization_with_covariance(rcs, (np.array(exact) + rng.normal(0, sigma, (6, 3))).tolist(),
                                                          sigma=sigma, unit_m=0.001)
    assert r["dof"] == 12 and r["global_test_passed"] in (True, False)
    assert len(r["local_tests"]) == 6 and len(r["residuals"]) == 6
    three = dropin.three_pts_localization_with_covariance(rcs[:3], exact[:3], sigma=sigma)
    cov3 = np.array(three["covariance"])
    assert cov3.shape == (6, 6) and np.allclose(cov3, cov3.T)
    spread = []
    for _ in range(400):
        noisy = (np.array(exact[:3]) + rng.normal(0, sigma, (3, 3))).tolist()
        frame = dropin.three_pts_localization(rcs[:3], noisy)
        spread.append(np.array(list(frame.point) if hasattr(frame, "point") else frame[0]))
    empirical = np.cov(np.array(spread).T)
    np.testing.assert_allclose(np.diag(empirical), np.diag(cov3[3:, 3:]), rtol=0.25)
