"""Test tracks that no policy was trained or validated on, written as `recorded` CSV
tracks (t, x, y, z; placed at the workspace centre with `placement: centre`):

- `configs/trajectories/lemniscate.csv`: a figure eight (lemniscate of Bernoulli, half
  width 0.45 m in x, 0.2 m in z) whose loop time shrinks from 5 s to 2 s over 12 s
  (peak speed 1.26 m/s);
- `configs/trajectories/pick_place.csv`: straight moves between four stations with a
  trapezoidal speed profile (1.5 m/s, 6 m/s^2) and 0.6 s holds, 12 s;
- `configs/trajectories/ellipse_slow.csv`: a slow ellipse (half axes 0.35 m in x, 0.2 m
  in z) whose loop time sweeps from 6 s to 3 s and back over 10 s (peak speed 0.72 m/s):
  where a controller's error is its precision, not its lag.

And a track to choose between trained policies with (a selection set: no policy trains on
it and no result is a test on it), so that a choice among seeds does not look at the
test paths:

- `configs/trajectories/lissajous.csv`: a 3:2 Lissajous figure (half widths 0.35 m in x,
  0.22 m in z) whose loop time shrinks from 6 s to 4 s and back over 12 s, its speed
  ramped up from rest over the first 1.5 s (peak speed 1.78 m/s).

    python scripts/make_unseen_tracks.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

DT = 0.01
OUT = Path(__file__).resolve().parents[1] / "configs" / "trajectories"
CENTRE = np.array([3.4, 1.5, 1.2])


def lemniscate() -> np.ndarray:
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    period = 5.0 + (2.0 - 5.0) * t / 12.0
    phase = 2 * np.pi * np.cumsum(DT / period)
    s, c = np.sin(phase), np.cos(phase)
    x = 0.45 * c / (1 + s**2)
    z = 0.4 * s * c / (1 + s**2)
    return np.column_stack([t, CENTRE[0] + x, np.full_like(t, CENTRE[1]), CENTRE[2] + z])


def move(start: np.ndarray, end: np.ndarray, v_max: float = 1.5, a_max: float = 6.0) -> np.ndarray:
    """Points every DT along a straight move with a trapezoidal (or triangular) speed profile."""
    distance = float(np.linalg.norm(end - start))
    t_acc = min(v_max / a_max, np.sqrt(distance / a_max))
    v_peak = a_max * t_acc
    t_total = 2 * t_acc + (distance - a_max * t_acc**2) / v_peak
    t = np.arange(0.0, t_total, DT)
    s = np.where(
        t < t_acc, 0.5 * a_max * t**2,
        np.where(t < t_total - t_acc, 0.5 * a_max * t_acc**2 + v_peak * (t - t_acc),
                 distance - 0.5 * a_max * (t_total - t) ** 2),
    )
    return start + np.outer(s / distance, end - start)


def pick_place() -> np.ndarray:
    stations = CENTRE + np.array([[-0.5, 0, -0.3], [0.5, 0, 0.3], [0.4, 0, -0.35], [-0.45, 0, 0.25], [-0.5, 0, -0.3]])
    points = [np.repeat(stations[:1], int(0.6 / DT), axis=0)]
    for a, b in zip(stations[:-1], stations[1:]):
        points += [move(a, b), np.repeat(b[None], int(0.6 / DT), axis=0)]
    xyz = np.concatenate(points)
    xyz = np.concatenate([xyz, np.repeat(xyz[-1:], max(0, int(12.0 / DT) + 1 - len(xyz)), axis=0)])
    t = np.arange(len(xyz)) * DT
    return np.column_stack([t, xyz])


def ellipse_slow() -> np.ndarray:
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    period = 6.0 - 3.0 * np.sin(np.pi * t / 10.0)
    phase = 2 * np.pi * np.cumsum(DT / period)
    x = 0.35 * np.sin(phase)
    z = 0.2 * (1 - np.cos(phase))
    return np.column_stack([t, CENTRE[0] + x, np.full_like(t, CENTRE[1]), CENTRE[2] + z])


def lissajous() -> np.ndarray:
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    period = 6.0 - 2.0 * np.sin(np.pi * t / 12.0)
    ramp = np.clip(t / 1.5, 0.0, 1.0)
    phase = 2 * np.pi * np.cumsum(DT * ramp**2 * (3 - 2 * ramp) / period)  # smoothstep from rest
    x = 0.35 * np.sin(3 * phase)
    z = 0.22 * np.sin(2 * phase)
    return np.column_stack([t, CENTRE[0] + x, np.full_like(t, CENTRE[1]), CENTRE[2] + z])


#: The test tracks, by the name of their CSV file.
TRACKS = {"lemniscate": lemniscate, "pick_place": pick_place, "ellipse_slow": ellipse_slow}
#: The selection tracks (for choosing among trained policies, never a test).
SELECTION_TRACKS = {"lissajous": lissajous}
#: Every track of this script.
ALL_TRACKS = {**TRACKS, **SELECTION_TRACKS}


def main() -> None:
    for name, make in ALL_TRACKS.items():
        track = make()
        path = OUT / f"{name}.csv"
        np.savetxt(path, track, fmt="%.6f", delimiter=",", header="t,x,y,z", comments="")
        speed = np.linalg.norm(np.diff(track[:, 1:], axis=0), axis=1) / DT
        print(f"{path}: {len(track)} points, {track[-1, 0]:.1f} s, peak speed {speed.max():.2f} m/s")


if __name__ == "__main__":
    main()
