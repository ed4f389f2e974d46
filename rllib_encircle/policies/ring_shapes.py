"""Shapes of the scripted controller's rings: a gap widened toward a direction, rings that straddle an obstacle
on the circle, and how far a ring's chords leave the success test's tolerance.

:func:`widen_ring` widens the gap that faces a direction (the herding horseshoe). Definition 1 accepts every
robot within ``radius_tolerance`` of the rho circle and every bearing-adjacent pair within ``spacing_tolerance``
of d. An even ring whose phase cannot keep every slot clear (an obstacle on a
crowded circle) can often still be encircled without a contact: widen the gap around the obstacle, narrow the
others, and move the two robots that bound it in or out (:func:`straddling_rings`); :func:`chord_excess` says how
far a ring's chords leave the tolerance.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """``angle`` wrapped to [-pi, pi), any shape."""
    return (angle + np.pi) % TWO_PI - np.pi


def widen_ring(aim: np.ndarray, count: np.ndarray, extra: np.ndarray, n_slots: int) -> tuple[np.ndarray, np.ndarray]:
    """Deform even rings so that the gap facing ``aim`` is wider by ``extra``, the other n - 1 gaps
    giving up the same angle evenly.

    Args:
        aim: (R, C) direction to widen toward, measured from each candidate ring's rank-0 slot (rad).
        count: (R,) n, robots in the ring.
        extra: (R,) widening (rad).
        n_slots: N, rank slots.

    Returns:
        miss: (R, C) angle from ``aim`` to the widened gap's bisector.
        shift: (R, C, N) angle to add to each rank's even slot.
    """
    n = count[:, None, None].astype(float)  # (R, 1, 1)
    even = TWO_PI / n[:, :, 0]  # (R, 1)
    wide = np.floor(np.mod(aim, TWO_PI) / even)  # (R, C) gap (k, k + 1) faces aim
    # Rank k + 1 + j moves by extra * (1/2 - j / (n - 1)).
    j = np.mod(np.arange(n_slots)[None, None, :] - wide[:, :, None] - 1, n)  # (R, C, N)
    shift = extra[:, None, None] * (0.5 - j / np.maximum(n - 1, 1))
    return wrap_angle(aim - (wide + 0.5) * even), shift


def blocking_obstacle(
    obstacles: np.ndarray, mask: np.ndarray, rho: float, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """The obstacle whose centre lies nearest the rho circle, per row, if within ``reach`` of it.

    Args:
        obstacles: (R, M, 2) relative to the target; mask: (R, M) bool.

    Returns:
        (R,) its bearing (rad) and (R,) bool, a row has one.
    """
    off = np.where(mask, np.abs(np.linalg.norm(obstacles, axis=-1) - rho), np.inf)  # (R, M)
    if off.shape[1] == 0:
        return np.zeros(off.shape[0]), np.zeros(off.shape[0], bool)
    nearest = np.argmin(off, axis=1)
    rows = np.arange(off.shape[0])
    point = obstacles[rows, nearest]  # (R, 2)
    return np.arctan2(point[:, 1], point[:, 0]), off[rows, nearest] <= reach


def straddling_rings(
    aim: np.ndarray, count: np.ndarray, n_slots: int, extras: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rings whose widest gap straddles ``aim``: even rings with one gap, centred on ``aim``, wider by each of
    ``extras`` (the other n - 1 gaps giving up the same angle evenly), and the two robots that bound it at each
    of ``radii``.

    Args:
        aim: (R,) bearing of the gap's centre (rad); count: (R,) n.
        extras: (E,) widenings (rad); radii: (Q,) radii of the two bounding slots (m).

    Returns:
        angles (R, C, N) and radii (R, C, N) of each rank's slot, and (R, C) bool, real candidates (the gap
        index below n); C = N * E * Q.
    """
    r = aim.shape[0]
    n = count[:, None].astype(float)  # (R, 1)
    even = 2.0 * np.pi / n
    k = np.arange(n_slots)[None, :]  # (1, N) which gap is the wide one
    phase = aim[:, None] - (k + 0.5) * even  # (R, K=N)
    rank = np.arange(n_slots)[None, None, :]  # (1, 1, N)
    angles, slot_r = [], []
    facing = np.broadcast_to((k + 0.5) * even, (r, n_slots))  # (R, K) gap k's centre, seen from rank 0
    for extra in extras:
        _, shift = widen_ring(facing, count, np.full(r, extra), n_slots)  # (R, K, N)
        base = phase[:, :, None] + rank * even[:, :, None] + shift  # (R, K, N)
        bounds = (rank == k[:, :, None]) | (rank == np.mod(k[:, :, None] + 1, n[:, :, None]))  # (R, K, N)
        for q in radii:
            angles.append(base)
            slot_r.append(np.where(bounds, q, np.nan))
    out_a = np.stack(angles, axis=2).reshape(r, -1, n_slots)  # (R, K*E*Q, N)
    out_r = np.stack(slot_r, axis=2).reshape(r, -1, n_slots)
    real = np.broadcast_to((k < n)[:, :, None], (r, n_slots, len(extras) * len(radii))).reshape(r, -1)
    return out_a, out_r, real


def chord_excess(
    points: np.ndarray, valid: np.ndarray, count: np.ndarray, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """(R, C) sum over bearing-adjacent rank pairs of how far each chord lies outside [low, high] (m).

    Args:
        points: (R, C, N, 2) slots by rank; valid: (R, N) rank k < n; count: (R,) n; low, high: (R,) bounds.
    """
    n_slots = points.shape[2]
    k = np.arange(n_slots)[None, :]
    nxt = np.where(k + 1 < count[:, None], k + 1, 0)  # (R, N)
    other = np.take_along_axis(points, np.broadcast_to(nxt[:, None, :, None], points.shape), axis=2)
    chord = np.sqrt(((points - other) ** 2).sum(-1))  # (R, C, N)
    excess = np.maximum(low[:, None, None] - chord, 0.0) + np.maximum(chord - high[:, None, None], 0.0)
    return (excess * (valid & (count[:, None] >= 2))[:, None, :]).sum(-1)
