"""The open-loop vehicle simulator of ``trainer simulate``, on arrays."""

from __future__ import annotations

import numpy as np

from ._shoal import simulate as _simulate

COLUMNS = ("t", "x", "y", "psi", "u", "v", "r")


def simulate(schedule, preset="paper", dt=0.1, current=(0.0, 0.0)):
    """One REMUS from rest at the origin under ``schedule``: rows ``(t_end s, thrust N,
    rudder deg)``, each in force until its ``t_end``. ``current`` is ``(speed m/s, direction deg)``,
    the direction the water flows toward, counter-clockwise from +x. Returns ``(steps + 1, 7)``
    rows ``t, x, y, psi, u, v, r`` (SI units, radians), as the CLI's CSV."""
    s = np.asarray(schedule, dtype=np.float64)
    if s.ndim != 2:
        raise ValueError("schedule: expected rows (t_end, x_prop, rudder_deg)")
    return _simulate(s, preset, float(dt), (float(current[0]), float(current[1])))
