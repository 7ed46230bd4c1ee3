"""The natural end effector of a model: the tip of its longest movable chain, never a finger.

:func:`natural_end_effector` (the site a default goal holds), :func:`chain_tips` (the tip of
every movable chain) and the finger / hand / tool-name rules they share. They read only the
model, so a robot opened from a scene file gets the same answer as the URDF importer.
"""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import NDArray

from ..model import JointKind, Model

__all__ = ["chain_tips", "natural_end_effector"]


# ---- the natural end effector ------------------------------------------------------------------------
_FINGER_NAME = re.compile(r"finger|thumb|knuckle|jaw", re.I)


_TOOL_NAME = re.compile(r"tcp|tool|grasp|endpoint|end_?effector|eef|(^|_)ee($|_)|gripper|hand|flange", re.I)


_SENSOR_NAME = re.compile(r"camera|optical|sensor|imu|range|sonar|laser|lidar|accel|visual|collision", re.I)


def natural_end_effector(model: Model) -> str | None:
    """The site a default goal should hold: the tip of the longest movable chain, fingers ignored.

    The rule (it reads only the model, so a robot opened from a scene file gets the same answer as
    the importer's :attr:`~ikcore.io.urdf.UrdfImport.end_effector`):

    1. **Finger joints** are moving joints that are short (at most 3 moving joints in the subtree
       they start, themselves included) and either are named like a finger (the joint's or the
       child link's name contains ``finger``, ``thumb``, ``knuckle`` or ``jaw``, any case), or are
       *jaws*: two or more sibling joints of one kind with finite limits and nothing moving below
       them, which are everything that moves below their parent (the Panda's and Baxter's
       prismatic fingers, R2-D2's revolute gripper; wheels are unlimited, so never jaws). The link
       a finger hangs from is a **hand**; finger links and everything below them are never
       candidates — unless nothing else moves at all (a gripper on its own: then its fingers are
       the only chains there are).
    2. **Candidates** are the model's sites outside fingers, plus (in the importer) each hand
       without a site of its own; when such a hand wins, the importer adds a site there named like
       the hand link (so a later call on the model finds it again).
    3. The best candidate has, in this order: the most degrees of freedom from the world (finger
       joints not counted) — the tip of the longest movable chain; then sits at or below a hand;
       then has a tool-like name (``tcp``, ``tool``, ``grasp``, ``endpoint``, ``end_effector``,
       ``eef``, ``ee``, ``gripper``, ``hand``, ``flange``: +1) rather than a sensor's (``camera``,
       ``optical``, ``sensor``, ``imu``, ``range``, ``sonar``, ``laser``, ``lidar``, ``accel``,
       ``visual``, ``collision``: −1); then hangs furthest beyond the last moving joint (most fixed
       joints after it: a TCP beyond a flange); then comes first in site order.

    Results on real robots: Panda → ``panda_grasptarget`` (the TCP below ``panda_hand``, not
    ``panda_leftfinger``); Sawyer → ``right_l6``; Baxter → ``right_gripper`` (its ``right_endpoint``
    frame); Laikago → ``FR_lower_leg`` (four equal legs: the first); Atlas → ``l_hand``; a bare
    gripper → its first finger tip. None when the model has no sites.
    """
    pick = _end_effector(model, hand_sites=False)
    return None if pick is None else pick[0]


def chain_tips(model: Model) -> tuple[tuple[str, int, bool], ...]:
    """The tips of the movable chains, fingers excluded: ``(name, body, is_site)`` per tip.

    A *tip* is a moving joint's body with no moving joint below it other than fingers (the
    finger rule of :func:`natural_end_effector`); each tip's frame is the best-ranked candidate
    (same ranking) among the sites on it or on the fixed frames below it — or, for a hand without
    a site of its own, the hand link (``is_site`` False: the caller adds a site named like it).
    Order: as the tips come in the model. A robot that moves nothing but fingers (a bare hand)
    gets its finger tips. Empty when nothing moves.
    """
    return _end_effector(model, hand_sites=True, tips=True)  # type: ignore[return-value]


def _end_effector(model: Model, *, hand_sites: bool, tips: bool = False):
    """``(site name, body)`` of :func:`natural_end_effector`; with ``hand_sites`` a hand without a
    site may win under its link's name (the caller then adds that site). With ``tips`` the best
    candidate of every chain tip instead (:func:`chain_tips`)."""
    nb = model.nb
    kids = model.children
    moving = np.asarray(model.joint_kind) != int(JointKind.FIXED)
    width = np.asarray(model.q_width)
    n_sub = moving.astype(int)  # moving joints in the subtree a body starts (itself included)
    for bi in range(nb - 1, -1, -1):  # bodies are in topological order
        if model.parent[bi] >= 0:
            n_sub[model.parent[bi]] += n_sub[bi]

    def limited(bi: int) -> bool:
        k = slice(int(model.q_start[bi]), int(model.q_start[bi] + width[bi]))
        return bool(np.all(np.isfinite(model.lower[k])) and np.all(np.isfinite(model.upper[k])))

    finger = np.zeros(nb, dtype=bool)  # the inboard joint is a finger joint
    for bi in range(nb):
        named = _FINGER_NAME.search(model.joint_names[bi]) or _FINGER_NAME.search(model.body_names[bi])
        finger[bi] = moving[bi] and n_sub[bi] <= 3 and bool(named)
    for h in range(nb):  # jaws: everything that moves below h is >= 2 limited, same-kind, bare joints
        below = [c for c in kids[h] if n_sub[c] > 0]
        if (
            len(below) >= 2
            and all(moving[c] and n_sub[c] == 1 and limited(c) for c in below)
            and len({int(model.joint_kind[c]) for c in below}) == 1
        ):
            finger[below] = True

    def choose(fingers: NDArray[np.bool_]) -> tuple[tuple[int, int, int, int, int], str, int] | None:
        in_finger = np.zeros(nb, dtype=bool)
        dof = np.zeros(nb, dtype=int)  # degrees of freedom from the world, fingers not counted
        under_hand = np.zeros(nb, dtype=bool)
        fixed_run = np.zeros(nb, dtype=int)  # fixed joints since the last moving one
        hands: list[int] = []
        for bi in range(nb):
            par = int(model.parent[bi])
            up_in = par >= 0 and in_finger[par]
            in_finger[bi] = up_in or fingers[bi]
            if fingers[bi] and not up_in and par >= 0 and par not in hands:
                hands.append(par)
            dof[bi] = (dof[par] if par >= 0 else 0) + (0 if in_finger[bi] else int(width[bi]))
            fixed_run[bi] = 0 if moving[bi] else (fixed_run[par] + 1 if par >= 0 else 1)
        for h in hands:  # hands and the fixed frames below them (fingers excluded)
            stack = [h]
            while stack:
                bi = stack.pop()
                under_hand[bi] = True
                stack.extend(c for c in kids[bi] if not in_finger[c])
        cands = [
            (sn, int(sb))
            for sn, sb in zip(model.site_names, model.site_body, strict=True)
            if not in_finger[sb]
        ]
        if hand_sites:
            cands += [
                (model.body_names[h], h)
                for h in hands
                if model.body_names[h] not in model.site_names and h not in model.site_body
            ]
        best = None
        # the chain tip a body belongs to: its last moving (non-finger) joint's body, when nothing
        # but fingers moves below that one (-1: no tip)
        last = np.full(nb, -1)
        moves_below = np.zeros(nb, dtype=bool)
        for bi in range(nb - 1, -1, -1):
            par = int(model.parent[bi])
            if par >= 0 and not in_finger[bi] and (moving[bi] or moves_below[bi]):
                moves_below[par] = True
        for bi in range(nb):
            par = int(model.parent[bi])
            if in_finger[bi]:
                continue
            last[bi] = bi if moving[bi] else (last[par] if par >= 0 else -1)
        per_tip: dict[int, tuple[tuple[int, int, int, int, int], str, int]] = {}
        for order, (sn, bi) in enumerate(cands):
            score = (1 if _TOOL_NAME.search(sn) else 0) - (1 if _SENSOR_NAME.search(sn) else 0)
            key = (int(dof[bi]), int(under_hand[bi]), score, int(fixed_run[bi]), -order)
            if best is None or key > best[0]:
                best = (key, sn, bi)
            t = int(last[bi])
            if t >= 0 and not moves_below[t] and (t not in per_tip or key > per_tip[t][0]):
                per_tip[t] = (key, sn, bi)
        if tips:
            return [per_tip[t] for t in sorted(per_tip)]
        return best

    if tips:
        found = choose(finger)
        if not found and finger.any():  # nothing but fingers moves: a bare hand's finger tips
            found = choose(np.zeros(nb, dtype=bool))
        return tuple((sn, bi, sn in model.site_names) for _, sn, bi in found)
    best = choose(finger)
    if (best is None or best[0][0] == 0) and finger.any():  # nothing but fingers moves
        best = choose(np.zeros(nb, dtype=bool))
    return None if best is None else (best[1], best[2])
