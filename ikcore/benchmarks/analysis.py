"""Analysis benchmark (``ikplay bench analysis``): maps, solution enumeration, manipulability.

Targets (issue 5, 2 cores): 2-DOF configuration-space error map at 256 × 256 ≤ 10 ms;
reachability map from 100,000 sampled configurations of a 7-DOF arm ≤ 50 ms; all distinct
solutions of one 7-DOF position target from 64 seeds ≤ 5 ms. Rows without a target are context.
"""

from __future__ import annotations

import numpy as np

from .. import forward_kinematics, presets, site_positions
from ..analysis import (
    cspace_map,
    find_solutions,
    is_connected,
    manipulability,
    reachability_map_2d,
    reachability_voxels,
    sample_site_points,
    two_link_region,
)
from ..problem import Problem, position_goal
from . import time_call


def _row(case: str, model: str, size: str, t: np.ndarray, target_ms: float | None = None, **extra) -> dict:
    med = float(np.median(t) * 1e3)
    row = {
        "case": case,
        "model": model,
        "size": size,
        "median_ms": med,
        "p95_ms": float(np.percentile(t, 95) * 1e3),
        "min_ms": float(t.min() * 1e3),
        "target_ms": "" if target_ms is None else target_ms,
        "ok": "" if target_ms is None else ("yes" if med <= target_ms else "NO"),
    }
    row.update(extra)
    return row


def run(quick: bool = False) -> list[dict]:
    """Measure every case; one row each."""
    rng = np.random.default_rng(0)
    rep = 5 if quick else 30
    rows: list[dict] = []

    # -- configuration-space maps -------------------------------------------------------------------
    two = presets.two_link_arm()
    pr2 = Problem(two, (position_goal("tip", [0.8, 0.0, 0.9]),))
    t = time_call(lambda: cspace_map(pr2, 0, 1, np.zeros(2), 256), repeat=rep, warmup=2)
    rows.append(_row("cspace_map error+singular", "two_link_arm", "256x256", t, 10.0))
    panda = presets.panda()
    prp = Problem(panda, (position_goal("flange", [0.4, 0.2, 0.5]),))
    t = time_call(lambda: cspace_map(prp, 1, 3, panda.rest, 256), repeat=max(rep // 3, 3), warmup=1)
    rows.append(_row("cspace_map error+singular", "panda (j2, j4)", "256x256", t))

    # -- reachability ---------------------------------------------------------------------------------
    N = 100_000
    t = time_call(lambda: reachability_voxels(panda, n_samples=N), repeat=max(rep // 2, 3), warmup=1)
    rows.append(_row("reachability voxels", "panda", f"{N} samples, 48 vox", t, 50.0))
    t = time_call(lambda: sample_site_points(panda, None, N), repeat=max(rep // 2, 3), warmup=1)
    rows.append(_row("lean FK positions (float32)", "panda", f"{N} configs", t))
    Q = panda.random_q(rng, N)
    t = time_call(
        lambda: site_positions(panda, forward_kinematics(panda, Q), [0]), repeat=3 if quick else 5, warmup=1
    )
    rows.append(_row("generic FK (ikcore.kinematics)", "panda", f"{N} configs", t))
    t = time_call(
        lambda: reachability_voxels(panda, n_samples=N, dexterity=True), repeat=max(rep // 3, 3), warmup=1
    )
    rows.append(_row("reachability voxels + dexterity", "panda", f"{N} samples", t))
    t = time_call(lambda: reachability_map_2d(panda, n_samples=N), repeat=max(rep // 3, 3), warmup=1)
    rows.append(_row("reachability slice y=0", "panda", f"{N} samples, auto res", t))
    three = presets.three_link_planar()
    t = time_call(lambda: reachability_map_2d(three, n_samples=N), repeat=max(rep // 3, 3), warmup=1)
    rows.append(_row("reachability map x-z + dexterity", "three_link_planar", f"{N} samples, 128^2", t))
    lim = two_link_region(presets.two_link_arm())
    P = rng.uniform(-2.2, 2.2, (N, 2))
    t = time_call(lambda: lim.contains(P), repeat=max(rep // 3, 3), warmup=1)
    rows.append(_row("exact 2-link region contains", "two_link_arm", f"{N} points", t))

    # -- solutions -----------------------------------------------------------------------------------
    targets = []
    for _ in range(6 if quick else 20):
        qt = panda.random_q(rng)
        targets.append(site_positions(panda, forward_kinematics(panda, qt))[0])
    times, counts, conv = [], [], []
    for tg in targets:
        pr = Problem(panda, (position_goal("flange", tg),))
        tt = time_call(lambda pr=pr: find_solutions(pr, panda.rest, 64), repeat=3 if quick else 5, warmup=1)
        times.extend(tt.tolist())  # pooled over targets and repetitions
        s = find_solutions(pr, panda.rest, 64)
        counts.append(s.count)
        conv.append(s.n_converged)
    rows.append(
        _row(
            "find_solutions multistart",
            "panda position",
            f"64 seeds, {len(targets)} targets",
            np.array(times),
            5.0,
            solutions=float(np.mean(counts)),
            converged=float(np.mean(conv)),
        )
    )
    pr = Problem(panda, (position_goal("flange", [0.0, 0.5, 0.8]),))
    sset = find_solutions(pr, panda.rest, 64)
    t = time_call(lambda: is_connected(sset), repeat=3 if quick else 5, warmup=1)
    c = is_connected(sset)
    rows.append(
        _row(
            "is_connected (null-space walks)",
            "panda position",
            f"{sset.count} solutions",
            t,
            components=c.n_components,
        )
    )
    pr2b = Problem(two, (position_goal("tip", [0.8, 0.0, 0.9]),))
    t = time_call(lambda: find_solutions(pr2b, np.zeros(2), 64, method="multistart"), repeat=rep, warmup=2)
    rows.append(_row("find_solutions multistart", "two_link_arm", "64 seeds", t))
    t = time_call(lambda: find_solutions(pr2b, np.zeros(2)), repeat=rep, warmup=2)
    rows.append(_row("find_solutions analytic", "two_link_arm", "2 branches", t))

    # -- manipulability -------------------------------------------------------------------------------
    q = panda.random_q(rng)
    t = time_call(lambda: manipulability(panda, q, rows="pose"), repeat=200 if quick else 1000, warmup=20)
    rows.append(_row("manipulability (6x7, null space)", "panda", "1 pose", t))
    Qb = panda.random_q(rng, 1000)
    t = time_call(lambda: manipulability(panda, Qb, rows="pose"), repeat=rep, warmup=2)
    rows.append(_row("manipulability batched", "panda", "1000 poses", t))
    return rows
