"""Editing a model from the UI: link lengths, joint limits, joint kinds, adding / removing links.

:class:`ikcore.Model` is immutable, so every edit rebuilds a new, validated model through
:class:`ikcore.ModelBuilder` (bad values raise :class:`ikcore.ModelError` naming the joint, and the
caller keeps the old model). :func:`remap_q` carries a configuration over by DOF name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ikcore import JointKind, Model, ModelBuilder
from ikcore.errors import ModelError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class _Body:
    name: str
    parent: str | None
    kind: JointKind
    axis: Array
    T_parent_joint: Array
    T_child_joint: Array
    lower: Array
    upper: Array
    rest: Array
    mass: float
    com: Array
    joint_name: str


def _bodies(model: Model) -> list[_Body]:
    out = []
    for b in range(model.nb):
        sl = slice(int(model.q_start[b]), int(model.q_start[b] + model.q_width[b]))
        p = int(model.parent[b])
        out.append(_Body(
            model.body_names[b], None if p < 0 else model.body_names[p], JointKind(int(model.joint_kind[b])),
            model.joint_axis[b].copy(), model.T_parent_joint[b].copy(), model.T_child_joint[b].copy(),
            model.lower[sl].copy(), model.upper[sl].copy(), model.rest[sl].copy(), float(model.body_mass[b]),
            model.body_com[b].copy(), model.joint_names[b],
        ))  # fmt: skip
    return out


def _sites(model: Model) -> list[tuple[str, str, Array]]:
    return [
        (model.site_names[s], model.body_names[int(model.site_body[s])], model.T_body_site[s].copy())
        for s in range(model.ns)
    ]


def _build(model: Model, bodies: list[_Body], sites: list[tuple[str, str, Array]]) -> Model:
    b = ModelBuilder(model.name)
    for s in bodies:
        n = s.kind.dof
        lo = None if n == 0 else [None if not math.isfinite(v) else v for v in s.lower]
        hi = None if n == 0 else [None if not math.isfinite(v) else v for v in s.upper]
        b.add_body(
            s.name, s.parent, s.kind, axis=s.axis, T_parent_joint=s.T_parent_joint, T_child_joint=s.T_child_joint,
            lower=None if lo is None else [(-np.inf if v is None else v) for v in lo],
            upper=None if hi is None else [(np.inf if v is None else v) for v in hi],
            rest=None if n == 0 else np.clip(s.rest, s.lower, s.upper), mass=s.mass, com=s.com,
            joint_name=s.joint_name,
        )  # fmt: skip
    for name, body, T in sites:
        b.add_site(name, body, T_body_site=T)
    b.set_planar(model.planar)
    return b.build()


def _link_vector(model: Model, b: int) -> tuple[Array, str, int]:
    """The link of body b: from its joint centre to its first child's joint (or its first site).
    Returns (vector in b's frame, "child" | "site", index)."""
    centre = model.T_child_joint[b, :3, 3]
    kids = model.children[b]
    if kids:
        return model.T_parent_joint[kids[0], :3, 3] - centre, "child", kids[0]
    sites = [s for s in range(model.ns) if int(model.site_body[s]) == b]
    if sites:
        return model.T_body_site[sites[0], :3, 3] - centre, "site", sites[0]
    return np.zeros(3), "none", -1


def link_length(model: Model, body: int) -> float:
    """Length (m) of body ``body``'s link (joint centre to the next joint or its site)."""
    v, _, _ = _link_vector(model, body)
    return float(np.linalg.norm(v))


def set_link_length(model: Model, body: int, length: float) -> Model:
    """A model whose link ``body`` has ``length`` (m): the next joint (or the site) moves along
    the link's direction; the body's centre of mass scales with it."""
    if not (math.isfinite(length) and length >= 0):
        raise ModelError(f"link {model.body_names[body]!r}: length {length!r} must be finite and >= 0")
    v, what, idx = _link_vector(model, body)
    if what == "none":
        raise ModelError(f"body {model.body_names[body]!r} has no link to resize (no child and no site)")
    n = float(np.linalg.norm(v))
    direction = v / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])
    centre = model.T_child_joint[body, :3, 3]
    bodies, sites = _bodies(model), _sites(model)
    if what == "child":
        T = bodies[idx].T_parent_joint.copy()
        T[:3, 3] = centre + direction * length
        bodies[idx] = replace(bodies[idx], T_parent_joint=T)
    else:
        name, bname, T = sites[idx]
        T = T.copy()
        T[:3, 3] = centre + direction * length
        sites[idx] = (name, bname, T)
    if n > 1e-12:
        bodies[body] = replace(bodies[body], com=centre + (bodies[body].com - centre) * (length / n))
    return _build(model, bodies, sites)


def set_joint_limits(model: Model, k: int, lower: float, upper: float) -> Model:
    """A model whose q entry ``k`` has limits [lower, upper] (±inf for none)."""
    j = int(model.dof_joint[k])
    i = k - int(model.q_start[j])
    bodies = _bodies(model)
    lo, hi = bodies[j].lower.copy(), bodies[j].upper.copy()
    lo[i], hi[i] = float(lower), float(upper)
    if lo[i] > hi[i]:
        raise ModelError(f"joint {model.joint_names[j]!r}: lower limit {lo[i]} exceeds upper limit {hi[i]}")
    bodies[j] = replace(bodies[j], lower=lo, upper=hi)
    return _build(model, bodies, _sites(model))


def set_joint_kind(model: Model, body: int, kind: JointKind | str) -> Model:
    """A model whose joint ``body`` is of another kind (pin ↔ prism ↔ ball ↔ fixed); its limits
    and rest value reset to the new kind's defaults (unlimited, zero)."""
    k = JointKind.parse(kind)
    if k is JointKind.FREE and model.parent[body] >= 0:
        raise ModelError("a free joint may only attach a body to the world")
    bodies = _bodies(model)
    n = k.dof
    bodies[body] = replace(
        bodies[body], kind=k, lower=np.full(n, -np.inf), upper=np.full(n, np.inf), rest=np.zeros(n)
    )
    return _build(model, bodies, _sites(model))


def add_link(model: Model) -> Model:
    """A model with one more revolute link at the end of the first site's chain: the new joint
    sits where the site was, turns about the same axis as the last joint, and the site moves to
    the new link's tip (same length as the last link)."""
    if not model.ns:
        raise ModelError("add a link needs a site to extend from (the model has none)")
    name, bname, T_site = _sites(model)[0]
    b = model.body_index(bname)
    L = max(link_length(model, b), 0.05)
    direction, _, _ = _link_vector(model, b)
    direction = (
        direction / np.linalg.norm(direction) if np.linalg.norm(direction) > 1e-12 else np.array([0, 0, 1.0])
    )
    bodies, sites = _bodies(model), _sites(model)
    k = 1
    while f"link{model.nb + k}" in model.body_names:
        k += 1
    new = f"link{model.nb + k}"
    T_joint = np.eye(4)
    T_joint[:3, 3] = T_site[:3, 3]
    axis = (
        model.joint_axis[b]
        if model.joint_kind[b] in (JointKind.REVOLUTE, JointKind.PRISMATIC)
        else np.array([0, 1.0, 0])
    )
    mass = bodies[b].mass
    bodies.append(
        _Body(
            new,
            bname,
            JointKind.REVOLUTE,
            axis.copy(),
            T_joint,
            np.eye(4),
            np.array([-np.inf]),
            np.array([np.inf]),
            np.zeros(1),
            mass,
            direction * L / 2,
            f"joint{model.nb + k}",
        )
    )
    T_new_site = T_site.copy()
    T_new_site[:3, 3] = direction * L
    sites[0] = (name, new, T_new_site)
    return _build(model, bodies, sites)


def remove_link(model: Model) -> Model:
    """A model without the last link of the first site's chain: the site moves to where that
    link's joint was, on its parent."""
    if not model.ns:
        raise ModelError("remove a link needs a site (the model has none)")
    name, bname, _ = _sites(model)[0]
    b = model.body_index(bname)
    if model.children[b] or model.parent[b] < 0:
        raise ModelError(f"body {bname!r} cannot be removed (it has children or is the root)")
    if any(int(model.site_body[s]) == b for s in range(1, model.ns)):
        raise ModelError(f"body {bname!r} carries other sites; remove them first")
    bodies = [s for s in _bodies(model) if s.name != bname]
    sites = _sites(model)
    T = np.eye(4)
    T[:3, 3] = model.T_parent_joint[b, :3, 3]
    sites[0] = (name, model.body_names[int(model.parent[b])], T)
    return _build(model, bodies, sites)


def remap_q(old: Model, q: Array, new: Model) -> Array:
    """``q`` of ``old`` carried over to ``new`` by DOF name (new entries take their rest value)."""
    out = new.rest.copy()
    index = {n: i for i, n in enumerate(old.dof_names)}
    for k, n in enumerate(new.dof_names):
        if n in index:
            out[k] = q[index[n]]
    return new.clip_to_limits(out)
