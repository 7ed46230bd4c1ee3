"""Humanoid row of ``ikplay bench solvers``: several goals with priorities, solved frame by frame.

Scene: :func:`ikcore.presets.humanoid` (40 DOF, free root). Goals per frame — both feet planted
(hard, level 0), the centre of mass's ground projection above the middle of the feet (level 1),
both hands on targets moving along circles of radius ``R`` (level 2, about 6 mm per frame at
the default speed): 4 goals + COM. Each frame is solved from the previous frame's answer (warm
start), the way the viewer drives it. Target (issue 4): median ≤ 2 ms per solve.

Figures: median / p95 wall time per solve (ms), median CPU time of this process per solve (ms;
less sensitive to other processes on a shared machine), median iterations, the fraction of frames
CONVERGED, the largest foot slide (m) and the largest COM ground-projection error (m) over the run.
"""

from __future__ import annotations

import time

import numpy as np

from .. import forward_kinematics, presets
from ..kinematics import center_of_mass, site_transforms
from ..model import Model
from ..problem import Problem, com_goal, foot_plant, position_goal
from ..solvers.prioritized import PrioritizedParams, solve

__all__ = ["humanoid_frames", "run"]


def humanoid_frames(
    n_frames: int, radius: float = 0.1, period: int = 100
) -> tuple[Model, list[Problem], np.ndarray]:
    """(model, list of Problems, q0): the benchmark's frames (also used by the tests)."""
    model = presets.humanoid()
    q0 = model.rest.copy()
    kin = forward_kinematics(model, q0)
    T = site_transforms(model, kin)
    site = {n: T[i] for i, n in enumerate(model.site_names)}
    feet_mid = 0.5 * (site["l_sole"][:3, 3] + site["r_sole"][:3, 3])
    plants = (foot_plant("l_sole", site["l_sole"]), foot_plant("r_sole", site["r_sole"]))
    com = com_goal(feet_mid, axes="xy", priority=1)
    # hands start 25 cm in front of the rest pose, at chest height
    cl = site["l_palm"][:3, 3] + np.array([0.25, 0.0, 0.35])
    cr = site["r_palm"][:3, 3] + np.array([0.25, 0.0, 0.35])
    problems = []
    for f in range(n_frames):
        a = 2 * np.pi * f / period
        dl = radius * np.array([0.0, np.cos(a) - 1.0, np.sin(a)])
        dr = radius * np.array([np.sin(a), 0.0, 1.0 - np.cos(a)])
        goals = (
            *plants,
            com,
            position_goal("l_palm", cl + dl, priority=2),
            position_goal("r_palm", cr + dr, priority=2),
        )
        problems.append(Problem(model, goals))
    return model, problems, q0


def run(quick: bool = False) -> list[dict]:
    """Solve the frames (200, or 60 when quick) after one settling solve; one row per mode."""
    n = 60 if quick else 200
    model, problems, q0 = humanoid_frames(n + 1)
    rows = []
    for mode in ("priority", "weighted"):
        params = PrioritizedParams(mode=mode)
        q = solve(problems[0], q0, params).q  # settle onto the first frame (not timed)
        times, cpu, iters, ok = [], [], [], []
        slide = com_err = 0.0
        kin0 = forward_kinematics(model, q)
        T0 = site_transforms(model, kin0, [model.site_index("l_sole"), model.site_index("r_sole")])
        for p in problems[1:]:
            t0, c0 = time.perf_counter(), time.process_time()
            res = solve(p, q, params)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            q = res.q
            iters.append(res.iterations)
            ok.append(res.status.ok)
            kin = forward_kinematics(model, q)
            T = site_transforms(model, kin, [model.site_index("l_sole"), model.site_index("r_sole")])
            slide = max(slide, float(np.abs(T[:, :3, 3] - T0[:, :3, 3]).max()))
            com_err = max(
                com_err, float(np.abs(center_of_mass(model, kin)[:2] - p.goals[2].target[:2]).max())
            )
        t = np.array(times) * 1e3
        rows.append(
            {
                "solver": "prioritized" if mode == "priority" else "weighted",
                "model": f"humanoid ({model.nq} DOF, 4 goals + COM)",
                "frames": n,
                "ms_median": float(np.median(t)),
                "ms_p95": float(np.percentile(t, 95)),
                "cpu_ms_median": float(np.median(cpu) * 1e3),
                "iterations_median": float(np.median(iters)),
                "converged": float(np.mean(ok)),
                "max_foot_slide_m": slide,
                "max_com_xy_error_m": com_err,
            }
        )
    return rows
