"""A drop-in for compas_mobile_robot_reloc (1.0.7): the same two functions with the same
arguments and return values, so a script switches by changing its import::

    from tsloc.compas import three_pts_localization, arbitrary_pts_localization

``arbitrary_pts_localization`` minimises the same objective as the original —
``Σ‖o + pˣ·x + pʸ·y + pᶻ·(x × y) − m‖²`` with ``x``, ``y`` orthonormal — but exactly, in closed
form: its global minimum, where the original's SLSQP from four starts may stop short. The
``_with_covariance`` variants also return the pose covariance and the tests.
"""

import json as _json

from . import _native

__all__ = [
    "three_pts_localization",
    "arbitrary_pts_localization",
    "three_pts_localization_with_covariance",
    "arbitrary_pts_localization_with_covariance",
]


def _coords(frame_or_pts):
    # A COMPAS Frame (anything with point, xaxis, yaxis) stands for its three defining points.
    if all(hasattr(frame_or_pts, a) for a in ("point", "xaxis", "yaxis")):
        o = list(frame_or_pts.point)
        x = list(frame_or_pts.xaxis)
        y = list(frame_or_pts.yaxis)
        return [o, [o[i] + x[i] for i in range(3)], [o[i] + y[i] for i in range(3)]]
    return [[float(c) for c in p] for p in frame_or_pts]


def _frame(origin, xaxis, yaxis):
    try:
        from compas.geometry import Frame
    except ImportError:
        return [list(origin), list(xaxis), list(yaxis)]
    return Frame(origin, xaxis, yaxis)


def three_pts_localization(rcs_coords, wcs_coords):
    """The robot base frame in WCS by the three-point method, as compas_mobile_robot_reloc
    computes it: the frame of the three RCS points (origin the first, x towards the second, the
    xy-plane through the third) mapped onto that of the three WCS points. Each argument is three
    points or a COMPAS ``Frame``. Returns a COMPAS ``Frame`` when COMPAS is installed, else
    ``[origin, x_axis, y_axis]``."""
    origin, x, y = _native.three_point_frame(_coords(rcs_coords), _coords(wcs_coords))
    return _frame(origin, x, y)


def arbitrary_pts_localization(rcs_coords, wcs_coords, plot_results=False, maxiter=200):
    """The robot base frame in WCS from any number (≥ 3) of point pairs: ``[origin, x_axis,
    y_axis]`` (lists of three floats; the axes unit vectors), the exact least-squares solution.
    ``plot_results`` and ``maxiter`` are accepted for compatibility: there is no iteration to
    plot or bound."""
    del plot_results, maxiter
    origin, x, y, _cost = _native.rigid_fit(_coords(rcs_coords), _coords(wcs_coords))
    return [list(origin), list(x), list(y)]


def three_pts_localization_with_covariance(rcs_coords, wcs_coords, sigma):
    """:func:`three_pts_localization` with the frame's 6×6 covariance over (δθ, δt) — rad² and
    the coordinates' unit² — for WCS coordinates with ``sigma`` (1σ per axis, the coordinates'
    unit), propagated linearly through the construction. Returns ``{"frame", "covariance"}``."""
    rcs, wcs = _coords(rcs_coords), _coords(wcs_coords)
    origin, x, y = _native.three_point_frame(rcs, wcs)
    return {
        "frame": _frame(origin, x, y),
        "covariance": _native.three_point_covariance(rcs, wcs, float(sigma)),
    }


def arbitrary_pts_localization_with_covariance(rcs_coords, wcs_coords, sigma, unit_m=1.0):
    """:func:`arbitrary_pts_localization` with tsloc's covariance and tests: WCS coordinates
    with ``sigma`` (1σ per axis, the coordinates' unit; ``unit_m`` is that unit in metres, e.g.
    0.001 for millimetres). The pose is the same least-squares one (no point is removed); the
    result also has ``covariance`` (6×6 over (δθ, δt), rad² and the coordinates' unit²),
    ``chi2``, ``dof``, ``p_value``, ``global_test_passed``, ``local_tests`` and ``residuals``
    (the coordinates' unit). Returns ``{"frame": [origin, x_axis, y_axis], ...}``."""
    rcs, wcs = _coords(rcs_coords), _coords(wcs_coords)
    r = _json.loads(_native.rigid_fit_with_covariance(rcs, wcs, float(sigma), float(unit_m)))
    rot, t = r["rotation"], r["translation"]
    scale = 1.0 / float(unit_m)
    cov = r["covariance"]
    for i in range(6):
        for j in range(6):
            cov[i][j] *= (scale if i >= 3 else 1.0) * (scale if j >= 3 else 1.0)
    return {
        "frame": [[c * scale for c in t], [rot[i][0] for i in range(3)], [rot[i][1] for i in range(3)]],
        "covariance": cov,
        "chi2": r["chi2"],
        "dof": r["dof"],
        "p_value": r["p_value"],
        "global_test_passed": r["global_test_passed"],
        "local_tests": r["local_tests"],
        "residuals": [[c * scale for c in p] for p in r["residuals"]],
    }
