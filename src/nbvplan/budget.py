"""Budgets and safety: flight time at a set speed, distance, and collision clearance of each leg.

The agent flies straight legs between capture positions (the paper's section 4.2). Travel starts
at the first base view. With ``mode="leg"`` (the paper's) a candidate is eligible at a step when
the leg to it (plus the capture time) fits in what is left of the time and distance budgets; with
``mode="tour"`` when the shortest tour found through the views so far plus it (cheapest insertion
into the current tour, which 2-opt keeps short; :class:`TourBudget`) fits the whole budget, since
an offline plan is flown as a tour. Either way the new legs must keep at least ``clearance``
metres from the current reconstruction along their whole length. The clearance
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

Fly = Literal["recon", "known-free"]
"""Where legs may go: anywhere keeping the clearance from the points reconstructed so far (space
not seen yet counts as free), or only through space the depth has shown free, with the clearance
to anything occupied or unknown (an occupancy map, :mod:`nbvplan.occupancy`)."""

BudgetMode = Literal["leg", "tour"]
"""How the budgets are spent: leg by leg in greedy order, or as the tour the plan will be flown as."""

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
    mode: BudgetMode = "leg"
    """Spend the budgets leg by leg in greedy order, or on the tour through the chosen views."""
    fly: Fly | None = None
    """Where legs may go (None: ``recon`` for plans; ``nbvplan next`` on recorded frames flies
    ``known-free``)."""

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
        if self.fly is not None and self.fly not in get_args(Fly):
            raise InputError(f"unknown --fly '{self.fly}'; choose one of: {', '.join(get_args(Fly))}")
        if self.fly == "known-free" and self.mode == "tour":
            raise InputError("--fly known-free checks each leg when it is chosen, so it spends budgets leg by leg; leave out --budget-mode tour")
        if self.mode not in get_args(BudgetMode):
            raise InputError(f"unknown --budget-mode '{self.mode}'; choose one of: {', '.join(get_args(BudgetMode))}")

    @property
    def active(self) -> bool:
        return (self.time_s is not None or self.distance_m is not None or self.clearance_m is not None
                or self.select != "gain" or self.fly == "known-free")

    @property
    def margin_m(self) -> float:
        """The clearance, metres (0 when none is set)."""
        return self.clearance_m or 0.0

    def reach_left_m(self, spent: dict) -> float:
        """The longest leg what is left of the time and distance budgets allows, metres (inf
        without them); ``spent`` holds the seconds (``"s"``) and metres (``"m"``) flown so far."""
        out = np.inf
        if self.time_s is not None:
            out = min(out, max(self.time_s - spent["s"] - self.capture_s, 0.0) * self.speed_mps)
        if self.distance_m is not None:
            out = min(out, self.distance_m - spent["m"])
        return float(out)

    def tour_seconds(self, length: float, legs: int) -> float:
        """Seconds a tour of ``length`` metres with ``legs`` legs costs, its captures included."""
        return float(length) / self.speed_mps + self.capture_s * legs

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
    start = np.asarray(start, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    out = np.full(len(ends), np.inf)
    if len(points) == 0:
        return out
    if np.isfinite(radius):
        if tree is None:
            from scipy.spatial import cKDTree  # deferred: SciPy's import is slow

            tree = cKDTree(points)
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


class TourBudget:
    """The tour through the views captured so far, kept for ``mode="tour"`` budgets.

    The tour is an open path from the first view through every view once. A new view goes where it
    lengthens the tour least (between two consecutive views, or after the last); after each
    insertion 2-opt moves (reversing a stretch of the path) run until none shortens it.
    Deterministic: the same views in the same order give the same tour.
    """

    def __init__(self, first: np.ndarray) -> None:
        self.path = [np.asarray(first, dtype=np.float64)]
        self.ids: list[int] = [0]
        """Index of each path stop in capture order (0: the first view)."""
        self.length = 0.0

    def insertion(self, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(C,)`` added length of the cheapest insertion of each candidate ``(C, 3)`` and ``(C,)``
        where (insert before path position ``k``; ``len(path)`` = after the last)."""
        p = np.stack(self.path)
        d = np.linalg.norm(np.asarray(candidates, dtype=np.float64)[:, None] - p[None], axis=2)  # (C, K)
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)  # (K-1,)
        between = d[:, :-1] + d[:, 1:] - seg[None] if len(p) > 1 else np.full((len(d), 0), np.inf)
        options = np.concatenate([between, d[:, -1:]], axis=1)  # (C, K): before stop k+1, or after the last
        k = np.argmin(options, axis=1)
        return options[np.arange(len(d)), k], k + 1

    def insert(self, position: np.ndarray, at: int, view_id: int) -> None:
        """Put a view at path position ``at``, then improve the path with 2-opt."""
        self.path.insert(at, np.asarray(position, dtype=np.float64))
        self.ids.insert(at, view_id)
        self._two_opt()
        p = np.stack(self.path)
        self.length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    def _two_opt(self) -> None:
        p = np.stack(self.path)
        n = len(p)
        improved = True
        while improved and n > 3:
            improved = False
            for i in range(1, n - 1):
                for j in range(i + 1, n):
                    a, b = p[i - 1], p[i]
                    c = p[j]
                    d = p[j + 1] if j + 1 < n else None
                    old = np.linalg.norm(b - a) + (np.linalg.norm(d - c) if d is not None else 0.0)
                    new = np.linalg.norm(c - a) + (np.linalg.norm(d - b) if d is not None else 0.0)
                    if new < old - 1e-9:
                        p[i : j + 1] = p[i : j + 1][::-1].copy()
                        self.ids[i : j + 1] = self.ids[i : j + 1][::-1]
                        improved = True
        self.path = list(p)
