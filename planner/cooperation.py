"""Cooperation in time and space, the paper's eq 32-38.

Timing model: every UAV is released at t = 0 and flies its path at one constant speed
V_i = L_i / T, so that all reach their targets at the common arrival time T. Then at any time t
every UAV is at the same *fraction* tau = t / T of its own path length: separation in time can be
checked in tau, with T = 1, whatever the common T turns out to be.

Shapes: waypoints (..., n_wp, 3), tau (..., n_t), positions (..., n_t, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner import compiled

# The planner keeps the planned speed this fraction of the speed range inside [Vmin, Vmax], so that
# the mission step (which shortens the path by flying turns as fly-by arcs) can still honour T.
SPEED_MARGIN_FRACTION = 0.05


def planning_speed_range(vmin: np.ndarray, vmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = SPEED_MARGIN_FRACTION * (vmax - vmin)
    return vmin + m, vmax - m


def arrival_window(length_m: np.ndarray, vmin: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Eq 34: [L / Vmax, L / Vmin] per UAV, shape (..., 2)."""
    return np.stack([length_m / vmax, length_m / vmin], axis=-1)


@dataclass(frozen=True)
class ArrivalTime:
    time_s: float  # common arrival time T (the best compromise when the windows do not overlap)
    overlap_s: tuple[float, float]  # [max Tmin, min Tmax]; empty when lo > hi
    feasible: bool  # eq 35
    gap_s: float  # how far apart the windows are (0 when they overlap)
    late_uav: int  # the UAV whose earliest arrival is latest (the one "out" when infeasible)
    early_uav: int  # the UAV whose latest arrival is earliest


def common_arrival_time(windows: np.ndarray, cruise_times_s: np.ndarray) -> ArrivalTime:
    """Eq 35 and the choice of T.

    windows (U, 2); cruise_times_s (U,) = L / V_cruise. T is the point of the overlap closest (least
    squares) to the cruise-speed times, i.e. their mean clipped into the overlap: the UAVs fly as
    close to their cruise speed as the common arrival allows."""
    lo_i = int(np.argmax(windows[:, 0]))
    hi_i = int(np.argmin(windows[:, 1]))
    lo, hi = float(windows[lo_i, 0]), float(windows[hi_i, 1])
    feasible = lo <= hi
    target = float(np.mean(cruise_times_s))
    T = float(np.clip(target, lo, hi)) if feasible else 0.5 * (lo + hi)
    return ArrivalTime(
        time_s=T, overlap_s=(lo, hi), feasible=feasible, gap_s=max(0.0, lo - hi), late_uav=lo_i, early_uav=hi_i
    )


def _fractions(wp: np.ndarray) -> np.ndarray:
    """Cumulative arc-length fraction at each waypoint, (..., n_wp), from 0 to 1."""
    seg = np.linalg.norm(np.diff(wp, axis=-2), axis=-1)
    cum = np.concatenate([np.zeros((*seg.shape[:-1], 1)), np.cumsum(seg, axis=-1)], axis=-1)
    total = cum[..., -1:]
    return cum / np.where(total > 0, total, 1.0)


def positions_at_fractions(wp: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Points at arc-length fractions tau in [0, 1] of each path.

    wp (..., n_wp, 3); tau (n_t,) or (..., n_t) with the same leading shape -> (..., n_t, 3).
    All rows are searched at once: row r's fractions are shifted by 2 r (they lie in [0, 1]), which
    makes one sorted 1-D array for np.searchsorted."""
    frac = _fractions(wp)  # (..., n_wp)
    lead, n_wp = frac.shape[:-1], frac.shape[-1]
    tau = np.broadcast_to(tau, (*lead, np.shape(tau)[-1]))
    n_t = tau.shape[-1]
    rows = int(np.prod(lead, dtype=np.int64))
    shift = 2.0 * np.arange(rows)[:, None]
    flat_frac = (frac.reshape(rows, n_wp)[:, 1:-1] + shift).reshape(-1)  # interior breakpoints
    # Leg index = number of the row's interior breakpoints at or below tau.
    k = np.searchsorted(flat_frac, (tau.reshape(rows, n_t) + shift).reshape(-1), side="right")
    k = k.reshape(rows, n_t) - np.arange(rows)[:, None] * (n_wp - 2)
    base = np.arange(rows)[:, None] * n_wp
    f_flat = frac.reshape(-1)
    f0 = f_flat[base + k]
    f1 = f_flat[base + k + 1]
    span = f1 - f0
    t = tau.reshape(rows, n_t)
    w = np.where(span > 0, (t - f0) / np.where(span > 0, span, 1.0), 0.0)
    wp_flat = wp.reshape(rows * n_wp, 3)
    p0 = wp_flat[base + k]
    p1 = wp_flat[base + k + 1]
    return (p0 + w[..., None] * (p1 - p0)).reshape(*lead, n_t, 3)


def min_separation(
    wp_a: np.ndarray, time_a_s: np.ndarray, wp_b: np.ndarray, time_b_s: np.ndarray, split_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact minimum distance between two UAVs before and after `split_s` (eq 33: D until 80 % of the
    flight time, d after), each flying its path at constant speed from t = 0 and arriving at its
    own time, then holding at its target.

    No sampling: between consecutive breakpoints (every waypoint passage of either UAV, each arrival,
    the split) both UAVs move on straight lines at constant velocity, so their relative position is
    linear in t and its smallest norm on the interval has a closed form. Two UAVs therefore cannot
    "pass each other between samples".

    wp_a, wp_b (..., n_wp, 3) broadcastable; time_a_s, time_b_s, split_s (...). Returns
    (min_early_m, min_late_m), each (...); inf where a phase is empty."""
    wp_a, wp_b = np.broadcast_arrays(wp_a, wp_b)
    lead = wp_a.shape[:-2]
    ta = np.broadcast_to(np.asarray(time_a_s, dtype=float), lead)
    tb = np.broadcast_to(np.asarray(time_b_s, dtype=float), lead)
    ts = np.broadcast_to(np.asarray(split_s, dtype=float), lead)
    t_end = np.maximum(ta, tb)
    bps = np.concatenate(
        [_fractions(wp_a) * ta[..., None], _fractions(wp_b) * tb[..., None], ts[..., None], t_end[..., None]], axis=-1
    )
    bps = np.sort(np.clip(bps, 0.0, t_end[..., None]), axis=-1)  # (..., K)
    tau_a = np.clip(bps / np.where(ta > 0, ta, 1.0)[..., None], 0.0, 1.0)
    tau_b = np.clip(bps / np.where(tb > 0, tb, 1.0)[..., None], 0.0, 1.0)
    rel = positions_at_fractions(wp_a, tau_a) - positions_at_fractions(wp_b, tau_b)  # (..., K, 3)
    dmin = _segment_minima(rel)  # (..., K-1)
    t0, t1 = bps[..., :-1], bps[..., 1:]
    early = t1 <= ts[..., None]
    late = t0 >= ts[..., None]
    min_early = np.where(early, dmin, np.inf).min(-1)
    min_late = np.where(late, dmin, np.inf).min(-1)
    return min_early, min_late


def _segment_minima(rel: np.ndarray) -> np.ndarray:
    """Smallest norm of a piecewise-linear relative position on each interval between breakpoints.
    rel (..., K, 3) -> (..., K - 1)."""
    r0, r1 = rel[..., :-1, :], rel[..., 1:, :]
    dr = r1 - r0
    dd = np.einsum("...i,...i->...", dr, dr)
    s = np.clip(-np.einsum("...i,...i->...", r0, dr) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(r0 + s[..., None] * dr, axis=-1)


def min_separation_common(
    cand: np.ndarray,
    ref: np.ndarray,
    split: float,
    use_compiled: bool | None = None,
    within_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """`min_separation` for the cooperative case, all UAVs arriving together (T = 1, split = 0.8),
    of every flock's candidates against every reference path, without broadcasting copies.

    cand (F, M, n_wp, 3), ref (R, n_wp, 3) -> (min_early, min_late), each (F, M, R). With the compiled
    kernel (planner.kernels, where numba is installed; `use_compiled=False` asks for this numpy reference)
    one loop per pair, no (F, M, R, K, 3) temporaries.

    within_m (the planner's D; flock f's own reference f is then not compared, inf): with the kernel, the
    pairs whose bounding boxes show them at least within_m apart and no closer than the candidate's
    closest pair found so far are left inf (see planner.kernels.min_separation_common). Whoever only
    asks, per candidate, which other UAVs come within within_m and how close the closest one comes (the
    planner's shortfall and eq 37) gets the exact answer; most pairs of many UAVs are skipped. The numpy
    version computes every pair."""
    F, M, n, _ = cand.shape
    if compiled.wanted(use_compiled):
        flat = np.ascontiguousarray(cand.reshape(F * M, n, 3), dtype=float)
        own = np.repeat(np.arange(F), M) if within_m is not None else np.full(F * M, -1)
        e, late_min = compiled.kernels().min_separation_common(
            flat, np.ascontiguousarray(ref, dtype=float), float(split), own,
            np.inf if within_m is None else float(within_m),
        )  # fmt: skip
        R = ref.shape[0]
        return e.reshape(F, M, R), late_min.reshape(F, M, R)
    R = ref.shape[0]
    fc = _fractions(cand)  # (F, M, n)
    fr = _fractions(ref)  # (R, n)
    bps = np.concatenate(
        [
            np.broadcast_to(fc[:, :, None, :], (F, M, R, n)),
            np.broadcast_to(fr[None, None, :, :], (F, M, R, n)),
            np.full((F, M, R, 1), split),
        ],
        axis=-1,
    )
    bps = np.sort(bps, axis=-1)  # (F, M, R, K)
    K = bps.shape[-1]
    pos_c = positions_at_fractions(cand.reshape(F * M, n, 3), bps.reshape(F * M, R * K)).reshape(F, M, R, K, 3)
    pos_r = positions_at_fractions(ref, bps.transpose(2, 0, 1, 3).reshape(R, F * M * K))
    pos_r = pos_r.reshape(R, F, M, K, 3).transpose(1, 2, 0, 3, 4)
    dmin = _segment_minima(pos_c - pos_r)  # (F, M, R, K - 1)
    early = bps[..., 1:] <= split
    late = bps[..., :-1] >= split
    return np.where(early, dmin, np.inf).min(-1), np.where(late, dmin, np.inf).min(-1)


def time_coefficient_from_gap(gap_s: np.ndarray, n_s: float, overlap: np.ndarray, floor_s: float = 1.0) -> np.ndarray:
    """Eq 38 given the largest cruise-time gap to the other UAVs (see time_coefficient)."""
    return np.where(overlap, n_s / np.maximum(gap_s, floor_s), 0.0)


def time_coefficient(
    t_self_s: np.ndarray, t_others_s: np.ndarray, n_s: float, overlap: np.ndarray, floor_s: float = 1.0
) -> np.ndarray:
    """Eq 38, as we read it: f_time = N / |T1 - T2| when the arrival windows overlap (the printed
    condition says "spatial" but this is the temporal requirement), else 0. |T1 - T2| is the gap
    between the cruise-speed arrival times; it is floored at floor_s so that equal times give the
    largest finite value N / floor_s instead of a division by zero, and taken as a magnitude (the
    printed T1 - T2 turns negative when UAV 2 is slower). With several other UAVs the largest gap
    counts (the least coordinated pair)."""
    gap = np.abs(t_self_s[..., None] - t_others_s).max(-1) if t_others_s.size else np.zeros_like(t_self_s)
    return time_coefficient_from_gap(gap, n_s, overlap, floor_s)


def run_out_velocity_mps(wp: np.ndarray, time_s: np.ndarray | float) -> np.ndarray:
    """Horizontal ground velocity (..., 3) with which a UAV leaves its target: along its last leg's
    horizontal direction at its mean ground speed L / T (z = 0: it levels off at the target).
    wp (..., n_wp, 3), time_s (...) broadcastable."""
    last = wp[..., -1, :] - wp[..., -2, :]
    horiz = np.concatenate([last[..., :2], np.zeros_like(last[..., 2:])], axis=-1)
    norm = np.linalg.norm(horiz, axis=-1, keepdims=True)
    length = np.linalg.norm(np.diff(wp, axis=-2), axis=-1).sum(-1)
    speed = length / np.maximum(np.asarray(time_s, dtype=float), 1e-9)
    return horiz / np.where(norm > 0, norm, 1.0) * speed[..., None]


def run_out_separation_m(
    target_a: np.ndarray,
    vel_a: np.ndarray,
    target_b: np.ndarray,
    vel_b: np.ndarray,
    run_out_s: float,
    skew_s: float,
    skew_step_s: float = 0.5,
    within_m: float | None = None,
    use_compiled: bool | None = None,
) -> np.ndarray:
    """Smallest distance between two UAVs flying straight on past their targets (the run-out), the
    first `run_out_s` after A's arrival, B arriving up to `skew_s` earlier or later than A: A at
    target_a + vel_a t, B at target_b + vel_b (t + s), t in [0, run_out_s], s in [-skew_s, skew_s]
    (sampled every skew_step_s, ends included); for t + s < 0, B is still on its last leg, which the
    same line describes. Exact in t (closed form for each s). All arrays (..., 3), broadcastable;
    returns (...).

    Why: the planned separation (eq 33) ends at the common arrival, but the UAVs fly on. Paths that
    converge on targets a few hundred metres apart cross just after them: on the paper's scenario two
    UAVs' last legs met 100-250 m past their targets, and any arrival skew over 1.25 s broke d there
    (ArduPlane SITL, files alone: 78 m, d = 100 m), before any end-loiter turn or stack level could
    take effect. A UAV turns only 20-60 m off its straight line in the first 5-10 s, so the straight
    run-out is what the end loiter inherits.

    within_m: compute only the pairs that could come closer than within_m, +inf for the rest. A pair is
    skipped when its targets are too far apart for the run-outs to meet: A stays within |vel_a| run_out_s
    of target_a and B within |vel_b| (run_out_s + skew_s) of target_b, so the distance is at least
    |target_a - target_b| minus both reaches. Whoever only asks whether the distance falls below within_m
    (the planner's run-out shortfall) gets the same answer; with many UAVs, whose targets lie kilometres
    apart, most pairs are skipped.

    With the compiled kernel (planner.kernels, where numba is installed; `use_compiled=False` asks for
    the numpy version below) one loop per pair, no (..., K, 3) temporaries."""
    if within_m is not None:
        ta, va, tb, vb = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (target_a, vel_a, target_b, vel_b)))
        reach = np.linalg.norm(va, axis=-1) * run_out_s + np.linalg.norm(vb, axis=-1) * (run_out_s + skew_s)
        near = np.linalg.norm(ta - tb, axis=-1) - reach < within_m
        out = np.full(near.shape, np.inf)
        if near.any():
            out[near] = run_out_separation_m(
                ta[near], va[near], tb[near], vb[near], run_out_s, skew_s, skew_step_s, use_compiled=use_compiled
            )
        return out
    n = max(1, round(2 * skew_s / skew_step_s)) if skew_s > 0 else 0
    skews = np.linspace(-skew_s, skew_s, n + 1) if n else np.zeros(1)
    if compiled.wanted(use_compiled):
        ta, va, tb, vb = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (target_a, vel_a, target_b, vel_b)))
        flat = [np.ascontiguousarray(a.reshape(-1, 3)) for a in (ta, va, tb, vb)]
        return compiled.kernels().run_out_separation(*flat, skews, float(run_out_s)).reshape(ta.shape[:-1])
    dp = (np.asarray(target_a, dtype=float) - np.asarray(target_b, dtype=float))[..., None, :]
    r0 = dp - np.asarray(vel_b, dtype=float)[..., None, :] * skews[:, None]  # (..., K, 3)
    dr = (np.asarray(vel_a, dtype=float) - np.asarray(vel_b, dtype=float))[..., None, :]
    dd = np.einsum("...i,...i->...", dr, dr)
    t = np.clip(-np.einsum("...i,...i->...", r0, dr) / np.where(dd > 0, dd, 1.0), 0.0, run_out_s)
    return np.linalg.norm(r0 + t[..., None] * dr, axis=-1).min(-1)
