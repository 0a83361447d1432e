"""tsloc: localise a mobile construction robot with a robotic total station.

The solver, the planner and the GSI reader of tsloc (Rust), with the same problem and result
schemas as the ``tsloc`` command line:

* :func:`solve` takes a problem dict (``tsloc solve``'s schema) and returns its result dict;
  :func:`solve_arrays` takes N×3 arrays and returns numpy arrays;
* :func:`plan` takes a site dict (``tsloc plan``'s schema) and returns the plan;
* :func:`read_gsi` reads a Leica GSI-8/16 file into ``tsloc gsi --json`` records;
* :mod:`tsloc.compas` is a drop-in for compas_mobile_robot_reloc's two functions.

Refusals raise :class:`ProblemError` (a ``ValueError``) with ``kind``, ``field`` and ``point``.
"""

import json as _json

from . import _native

__all__ = ["ProblemError", "SolveError", "solve", "solve_arrays", "plan", "read_gsi"]

SolveError = _native.SolveError


class ProblemError(ValueError):
    """A problem, site or plan tsloc refused: ``kind`` (``invalid-input``, ``degenerate``,
    ``capacity``, ``numerical``, ``plan``), ``field`` (the input's path, e.g.
    ``points[2].polar``) and ``point`` (the input point's index) where known."""

    def __init__(self, message, kind=None, field=None, point=None):
        super().__init__(message)
        self.kind = kind
        self.field = field
        self.point = point


def _checked(result):
    if not result.get("ok"):
        raise ProblemError(
            result.get("error", "refused"),
            kind=result.get("kind"),
            field=result.get("field"),
            point=result.get("point"),
        )
    return result


def _text(obj, what):
    try:
        return _json.dumps(obj, allow_nan=False)
    except (TypeError, ValueError, RecursionError) as e:
        raise ProblemError("%s is not JSON: %s" % (what, e), kind="invalid-input") from None


def solve(problem):
    """Solves one registration problem given as a dict in ``tsloc solve``'s schema
    (``instrument``, ``points`` with ``robot`` and ``polar`` or ``station``, and optionally
    ``method``, ``point_sigma_mm``, ``targets``, ``alpha_global``, ``alpha_local``,
    ``reject_blunders``) and returns the result dict (``rotation``, ``translation``,
    ``covariance``, the tests, the targets). Raises :class:`ProblemError`."""
    if not isinstance(problem, dict):
        raise ProblemError("a problem is a dict", kind="invalid-input")
    return _checked(_json.loads(_native.solve_json(_text(problem, "the problem"))))


def solve_arrays(robot, polar=None, station=None, *, instrument="pos150", method="ml",
                 point_sigma_mm=0.0, targets=None, reject_blunders=True):
    """The numpy form of :func:`solve`: ``robot`` (N×3, metres, base frame) and either ``polar``
    (N×3: Hz, V in radians, slope distance in metres) or ``station`` (N×3, metres). Returns the
    result with ``rotation`` (3×3), ``translation`` (3), ``covariance`` (6×6), ``residuals``
    (N×3) and the targets' ``station`` and ``covariance`` as numpy arrays."""
    import numpy as np

    robot = np.asarray(robot, dtype=float)
    if (polar is None) == (station is None):
        raise ProblemError("give either polar or station", kind="invalid-input")
    other = np.asarray(polar if polar is not None else station, dtype=float)
    if robot.ndim != 2 or robot.shape[1:] != (3,) or other.shape != robot.shape:
        raise ProblemError(
            "robot and %s must both be N×3 arrays (got %s and %s)"
            % ("polar" if polar is not None else "station", robot.shape, other.shape),
            kind="invalid-input",
        )
    points = []
    for r, o in zip(robot.tolist(), other.tolist()):
        if polar is not None:
            points.append({"robot": r, "polar": {"hz": o[0], "v": o[1], "sd": o[2]}})
        else:
            points.append({"robot": r, "station": o})
    problem = {
        "instrument": instrument,
        "method": method,
        "point_sigma_mm": float(point_sigma_mm),
        "points": points,
        "reject_blunders": bool(reject_blunders),
    }
    if targets is not None:
        problem["targets"] = np.asarray(targets, dtype=float).reshape(-1, 3).tolist()
    result = solve(problem)
    for key in ("rotation", "translation", "covariance", "residuals"):
        result[key] = np.asarray(result[key], dtype=float)
    for t in result["targets"]:
        for key in ("robot", "station", "covariance"):
            t[key] = np.asarray(t[key], dtype=float)
    return result


def plan(site):
    """Plans the prism positions for one setup from a site dict in ``tsloc plan``'s schema
    (``station``, ``instrument``, ``targets``, and optionally ``workspace``, ``n``, ``method``,
    ``obstacles``, ``end_effector``, ``point_sigma_mm``); returns ``tsloc plan --json``'s
    object. Raises :class:`ProblemError`."""
    if not isinstance(site, dict):
        raise ProblemError("a site is a dict", kind="invalid-input")
    return _checked(_json.loads(_native.plan_json(_text(site, "the site"))))


def read_gsi(path):
    """Every block of a Leica GSI-8/GSI-16 file as ``tsloc gsi --json`` records: ``line``,
    ``format`` and ``words`` (``wi``, ``raw``, ``value`` in SI units or text, ``unit``), or
    ``line`` and ``error`` for a block that cannot be read."""
    import os

    return _json.loads(_native.read_gsi_json(os.fspath(path)))
