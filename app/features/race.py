"""Race mode made visible: one colour per solver, every solver's end-effector trail, and a
synchronised playback of the iterations (iteration k of every solver at once).

Every solver that takes the goals solves the same problem from the same start
(:func:`app.base.solving.run_race`). They often end in the same pose, so their final ghosts overlap;
the difference is in how they got there: the trail of the end effector over the iterates
(``Trace.q`` through forward kinematics) and the playback, which shows the pose of every solver
at the same iteration k. The colour of a solver is fixed by its place in the solver list, and
is the same in the ghosts, the trails, the convergence plot, the race table and the legend.
"""

from __future__ import annotations

import numpy as np

from app.base import solving
from app.base.palette import DARK, Palette
from app.base.state import AppState
from ikcore import forward_kinematics, site_positions
from ikcore.problem import SolveResult

PLAYBACK_ITERATIONS_PER_S = 4.0
"""playback speed: iterations shown per second (slow enough to follow one step of each)."""


def race_colour(name: str, pal: Palette = DARK) -> tuple[float, float, float]:
    """The colour of solver ``name`` in ``pal`` (by its place in the solver list; a user's
    solver by its name)."""
    names = solving.solver_names()
    k = names.index(name) if name in names else sum(map(ord, name))
    return pal.race[k % len(pal.race)]


def race_length(state: AppState) -> int:
    """Iterations of the longest raced solve (0 without a race or traces)."""
    return max((len(r.trace.q) - 1 for r in state.race.values() if r.trace is not None), default=0)


def race_pose(result: SolveResult, step: int | None) -> np.ndarray:
    """The configuration a solver had after ``step`` iterations (its last one once it stopped;
    ``None`` = its answer)."""
    if step is None or result.trace is None or not len(result.trace.q):
        return result.q
    return result.trace.q[min(int(step), len(result.trace.q) - 1)]


def trail_site(state: AppState) -> int | None:
    """The site whose path the trails draw: the selected goal's, else the first goal's with one."""
    order = [state.selected_goal, *range(len(state.goals))]
    for i in order:
        if 0 <= i < len(state.goals) and state.goals[i].site is not None:
            return state.model.site_index(state.goals[i].site)
    return None


def trail(state: AppState, result: SolveResult) -> np.ndarray:
    """(k, 3) world positions of the trail site over the solver's iterates (empty without a
    trace), metres."""
    site = trail_site(state)
    if site is None or result.trace is None or not len(result.trace.q):
        return np.zeros((0, 3))
    Q = np.asarray(result.trace.q, dtype=np.float64)
    return site_positions(state.model, forward_kinematics(state.model, Q), [site])[:, 0]


class TrailCache:
    """The trails of the current race, computed once per race and trail site (a frame then only
    draws them)."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._trails: dict[str, np.ndarray] = {}

    def trails(self, state: AppState) -> dict[str, np.ndarray]:
        """Solver name -> (k, 3) trail, for every raced solver."""
        key = (state.race, state.model, trail_site(state))
        if self._key is None or any(a is not b for a, b in zip(self._key, key, strict=True)):
            self._key = key
            self._trails = {name: trail(state, r) for name, r in state.race.items()}
        return self._trails


def advance(state: AppState, dt: float) -> None:
    """Playback: move the shown iteration on by ``dt`` seconds; stop at the last iteration."""
    if not state.race_playing or not state.race:
        return
    n = race_length(state)
    state.race_clock += dt
    step = int(state.race_clock * PLAYBACK_ITERATIONS_PER_S)
    if step >= n:
        state.race_step, state.race_playing = n, False
    else:
        state.race_step = step
