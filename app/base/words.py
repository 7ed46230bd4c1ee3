"""The lecture's words for what the UI shows: pin / ball / prism, θᵢ for joints without better
names, subscripts. One place, so every panel, overlay and formula says the same thing.

* Joint kinds: the lecture says *pin* (1 rotation), *prism* (1 slide), *ball* (3 rotations);
  URDF says revolute / prismatic and has no ball (a ball is three revolutes or "floating").
  :func:`kind_word` gives the lecture's word, :func:`kind_tooltip` both.
* Joint (q entry) names: :func:`dof_label` is the name the UI writes beside a q entry — the
  model's own name when it has a real one (``elbow``, ``panda_link4_joint``), the lecture's symbol
  when the name is only a number (``joint1``, ``j3``: the presets' planar arms and chains): θᵢ for a
  pin, dᵢ for a prism, rᵢ for a ball's rotation vector. :func:`dof_symbol` is the symbol alone
  (what the formulas write), i counting the q entries from 1.
"""

from __future__ import annotations

import re

from ikcore import JointKind, Model

_SUB = str.maketrans("0123456789+-()", "₀₁₂₃₄₅₆₇₈₉₊₋₍₎")

KIND_WORDS: dict[JointKind, str] = {
    JointKind.REVOLUTE: "pin",
    JointKind.PRISMATIC: "prism",
    JointKind.BALL: "ball",
    JointKind.FIXED: "fixed",
    JointKind.FREE: "free",
}
"""the lecture's word for each joint kind."""

_KIND_HELP: dict[JointKind, str] = {
    JointKind.REVOLUTE: "pin: 1 DOF, a rotation θ about its axis (URDF calls it a revolute joint)",
    JointKind.PRISMATIC: "prism: 1 DOF, a slide d along its axis (URDF calls it a prismatic joint)",
    JointKind.BALL: "ball: 3 DOF, a rotation vector r, R = exp([r]×) (Rodrigues; URDF has no ball joint)",
    JointKind.FIXED: "fixed: 0 DOF, a rigid offset (URDF: fixed)",
    JointKind.FREE: "free: 6 DOF, the root's translation and rotation (URDF: floating)",
}

_GENERIC = re.compile(r"^(joint|j|q|link|dof)_?(\d+)$", re.IGNORECASE)


def sub(text: object) -> str:
    """``text`` in Unicode subscripts (digits, + − and parentheses): ``sub(12)`` = "₁₂"."""
    return str(text).translate(_SUB)


def kind_word(kind: JointKind | int) -> str:
    """The lecture's word for a joint kind: "pin", "prism", "ball", "fixed", "free"."""
    return KIND_WORDS[JointKind(int(kind))]


def kind_tooltip(kind: JointKind | int) -> str:
    """One line: the lecture's word, its DOF and motion, and the URDF word."""
    return _KIND_HELP[JointKind(int(kind))]


def dof_symbol(model: Model, k: int) -> str:
    """The maths symbol of q entry ``k``: θ₃ (pin), d₃ (prism), r₂ₓ… (a ball's rotation-vector
    entries: r with the joint's first entry number, then x / y / z), t / r for a free root."""
    kind = JointKind(int(model.dof_kind[k]))
    if kind is JointKind.REVOLUTE:
        return f"θ{sub(k + 1)}"
    if kind is JointKind.PRISMATIC:
        return f"d{sub(k + 1)}"
    j = int(model.dof_joint[k])
    i = k - int(model.q_start[j])
    if kind is JointKind.BALL:
        return f"r{sub(int(model.q_start[j]) + 1)}[{'xyz'[i]}]"
    return f"{'t' if i < 3 else 'r'}[{'xyz'[i % 3]}]"  # free root


def has_generic_name(model: Model, k: int) -> bool:
    """True when q entry ``k``'s name is only a number (``joint1``, ``j3``, ``q2``)."""
    return bool(_GENERIC.match(model.dof_names[k]))


def dof_label(model: Model, k: int) -> str:
    """The name the UI writes for q entry ``k``: the model's name when it says something, else
    the lecture's symbol (:func:`dof_symbol`)."""
    return dof_symbol(model, k) if has_generic_name(model, k) else model.dof_names[k]


def joint_label(model: Model, b: int) -> str:
    """The name the UI writes for body ``b``'s inboard joint: like :func:`dof_label` for a
    1-DOF joint, the model's joint name otherwise."""
    if int(model.q_width[b]) == 1:
        return dof_label(model, int(model.q_start[b]))
    return model.joint_names[b]
