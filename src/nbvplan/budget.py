"""Budgets and safety: flight time at a set speed, distance, and collision clearance of each leg.

The agent flies straight legs between capture positions (the paper's section 4.2). Travel starts
at the first base view. A candidate is eligible at a step when the leg to it (plus the capture
time) fits in what is left of the time and distance budgets, and when the straight leg keeps at
least ``clearance`` metres from the current reconstruction along its whole length. The clearance
test is exact: every reconstruction point within the ball around the leg's midpoint that holds
the leg's clearance capsule (from a KD-tree) is tested by its point-to-segment distance.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from .errors import InputError

# SciPy is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

Select = Literal["gain", "gain-per-second"]
"""The greedy choice: the best score, or the best score per second of leg and capture time."""

MPH = 0.44704
"""Metres per second in one mile per hour (exact: 1609.344 m / 3600 s)."""

_UNITS = {"m/s": 1.0, "mps": 1.0, "km/h": 1.0 / 3.6, "kmh": 1.0 / 3.6, "kph": 1.0 / 3.6, "mph": MPH}


def parse_speed(text: str | float) -> float:
    """Speed in m/s from ``4mph``, ``1.8m/s``, ``6.5km/h`` or a bare number (m/s)."""
    if isinstance(text, (int, float)):
        value, unit = float(text), "m/s"
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([a-zA-Z/]*)\s*", str(text))
        if not m:
            raise InputError(f"speed '{text}' is not a number with a unit; give e.g. 4mph, 1.8m/s or 6.5km/h")
        value, unit = float(m.group(1)), (m.group(2).lower() or "m/s")
        if unit not in _UNITS:
            raise InputError(f"unknown speed unit '{m.group(2)}' in '{text}'; use mph, m/s or km/h")
    speed = value * _UNITS[unit]
    if not np.isfinite(speed) or speed <= 0:
        raise InputError(f"speed '{text}' is not positive; give e.g. 4mph")
    return speed


@dataclass(frozen=True)
class Budget:
    """Limits on a plan beyond its number of views."""

    time_s: float | None = None
    """Flight (plus capture) time budget, seconds."""
    distance_m: float | None = None
    """Travel distance budget, metres."""
    speed_mps: float = 4 * MPH
    """Flight speed, m/s (default 4 mph, the paper's)."""
    capture_s: float = 0.0
    """Time each capture after the first costs, seconds (counts against the time budget)."""
    clearance_m: float | None = None
    """Least distance every leg keeps from the reconstruction, metres."""
    select: Select = "gain"
    """Greedy choice: the best score, or the best score per second of leg and capture time."""

    def __post_init__(self) -> None:
        for name in ("time_s", "distance_m", "clearance_m"):
            v = getattr(self, name)
            if v is not None and (not np.isfinite(v) or v <= 0):
                flag = {"time_s": "--time-budget", "distance_m": "--distance-budget", "clearance_m": "--clearance"}[name]
                raise InputError(f"{flag} {v} is not positive; give a positive number or leave it out")
        if not np.isfinite(self.speed_mps) or self.speed_mps <= 0:
            raise InputError(f"speed {self.speed_mps} m/s is not positive; give e.g. --speed 4mph")
        if not np.isfinite(self.capture_s) or self.capture_s < 0:
            raise InputError(f"--capture-time {self.capture_s} is negative; give 0 or more seconds")
        if self.select not in get_args(Select):
            raise InputError(f"unknown --select '{self.select}'; choose one of: {', '.join(get_args(Select))}")

    @property
    def active(self) -> bool:
        return self.time_s is not None or self.distance_m is not None or self.clearance_m is not None or self.select != "gain"

    def leg_seconds(self, length: np.ndarray) -> np.ndarray:
        """Seconds a leg of ``length`` metres costs, its capture included."""
        return np.asarray(length) / self.speed_mps + self.capture_s


def segment_clearance(start: np.ndarray, ends: np.ndarray, points: np.ndarray, radius: float, tree=None) -> np.ndarray:
    """Least distance from each straight leg ``start -> ends[i]`` to ``points``, up to ``radius``.

    Parameters
    ----------
    start : (3,) float
        Start of every leg, metres.
    ends : (C, 3) float
        Ends of the legs.
    points : (M, 3) float
        Obstacle points (the reconstruction).
    radius : float
        Distances above it are reported as ``inf`` (only "at least ``radius``" matters).

    Returns
    -------
    clearance : (C,) float64
        Exact point-to-segment minimum over the points within ``radius`` of the leg, else inf.
    """
    from scipy.spatial import cKDTree

    start = np.asarray(start, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    out = np.full(len(ends), np.inf)
    if len(points) == 0:
        return out
    if np.isfinite(radius):
        tree = tree or cKDTree(points)
        mids = 0.5 * (start + ends)
        half = 0.5 * np.linalg.norm(ends - start, axis=1)
        near = tree.query_ball_point(mids, half + radius)
    else:  # every point counts: no neighbourhood to find
        near = [slice(None)] * len(ends)
    for i, idx in enumerate(near):
        if isinstance(idx, list) and not idx:
            continue
        p = points[idx]
        d = ends[i] - start
        dd = float(d @ d)
        t = np.clip(((p - start) @ d) / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(p))
        dist = np.linalg.norm(p - (start + t[:, None] * d), axis=1)
        m = float(dist.min())
        out[i] = m if m <= radius else np.inf
    return out
