"""Humanoid row of ``ikplay bench solvers``: several goals with priorities, solved frame by frame.

Scene: :func:`ikcore.presets.humanoid` (40 DOF, free root). Goals per frame — both feet planted
(hard, level 0), the centre of mass's ground projection above the middle of the feet (level 1),
both hands on targets moving along circles of radius ``R`` (level 2, about 6 mm per frame at
the default speed): 4 goals + COM. Each frame is solved from the previous frame's answer (warm
start), the way the viewer drives it. Target (issue 4): median ≤ 2 ms per solve.

Figures: median / p95 wall time per solve (ms), median CPU time of this process per solve (ms;
less sensitive to other processes on a shared machine), median iterations, the fraction of frames
CONVERGED, the largest foot slide (m) and the largest COM ground-projection error (m) over the run.

A third row drags the preset scene's left hand FAR (issue 13, :func:`far_drag_targets`: a loop
1.8 m across and 1.2 m up, mostly out of reach) with the preset's own solver and settings, the
rest-pose prior and the viewer's 100-iteration cap: the feet must hold (≤ 1e-6 m) at every frame.
"""

from __future__ import annotations

import time

import numpy as np

from .. import forward_kinematics, presets
from ..kinematics import center_of_mass, site_transforms
from ..model import Model
from ..problem import Problem, com_goal, foot_plant, position_goal
from ..solvers.prioritized import solve
from ..solvers.prioritized.params import PrioritizedParams

__all__ = ["far_drag_targets", "humanoid_frames", "run"]


def far_drag_targets(start: np.ndarray, n_frames: int) -> list[np.ndarray]:
    """The far drag of a hand target from ``start`` (m): ``n_frames + 1`` points of the loop
    ``start + (0.9 sin a, 0.6 (1 − cos a), 0.5 sin 2a)``, a = 2πk/n — 1.8 m across, 1.2 m up
    (also used by tests/ikcore/test_hard_goals.py)."""
    out = []
    for k in range(n_frames + 1):
        a = 2 * np.pi * k / n_frames
        d = np.array([0.9 * np.sin(a), 0.6 * (1 - np.cos(a)), 0.5 * np.sin(2 * a)])
        out.append(np.asarray(start, float) + d)
    return out


def _preset_far_drag(n: int) -> dict:
    """The humanoid preset's far drag with its own solver settings (one row)."""
    import dataclasses

    from .. import solvers
    from ..io import load_scene, preset_path

    scene = load_scene(preset_path("humanoid"))
    info = solvers.get_solver(scene.solver)
    known = {f.name for f in dataclasses.fields(info.params_type)}
    params = info.params_type(**{k: v for k, v in scene.solver_params.items() if k in known})
    hand = next(i for i, g in enumerate(scene.goals) if g.label == "left hand")
    q = scene.model.clip_to_limits(scene.start_q)
    times, cpu, iters, ok, feet = [], [], [], [], 0.0
    for p in far_drag_targets(np.array(scene.goals[hand].target), n):
        goals = list(scene.goals)
        goals[hand] = goals[hand].with_target(p)
        t0, c0 = time.perf_counter(), time.process_time()
        problem = Problem(
            scene.model,
            tuple(goals),
            max_iterations=100,
            rest_weight=float(scene.settings.get("rest_weight", 0)),
        )
        res = solvers.solve(problem, q, params)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        q = res.q
        iters.append(res.iterations)
        ok.append(res.status.ok)
        feet = max(feet, *(g.position_residual for g in res.goals if g.hard))
    return _row(
        f"{scene.solver} (preset settings, far drag)", scene.model, n, times, cpu, iters, ok, feet, ""
    )


def _row(
    solver: str,
    model: Model,
    frames: int,
    times: list,
    cpu: list,
    iters: list,
    ok: list,
    slide: float,
    com: float | str,
) -> dict:
    """One table row of ``frames`` frames from the per-frame wall times (s), CPU times (s),
    iterations and outcomes, the largest foot slide (m) and COM error (m, "" when not measured)."""
    t = np.array(times) * 1e3
    return {
        "solver": solver,
        "model": f"humanoid ({model.nq} DOF, 4 goals + COM)",
        "frames": frames,
        "ms_median": float(np.median(t)),
        "ms_p95": float(np.percentile(t, 95)),
        "cpu_ms_median": float(np.median(cpu) * 1e3),
        "iterations_median": float(np.median(iters)),
        "converged": float(np.mean(ok)),
        "max_foot_slide_m": slide,
        "max_com_xy_error_m": com,
    }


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
        name = "prioritized" if mode == "priority" else "weighted"
        rows.append(_row(name, model, n, times, cpu, iters, ok, slide, com_err))
    rows.append(_preset_far_drag(n))
    return rows
