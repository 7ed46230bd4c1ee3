"""Building a :class:`~ikcore.model.Model`: :class:`ModelBuilder` (bodies, joints and sites added one
by one, checked as they come, frozen by ``build``) and :func:`chain`, a serial chain in one call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ModelError
from .model import (
    MAX_BODIES,
    JointKind,
    Model,
    _check_dof_values,
    _check_inertia,
    _check_placement,
    _readonly,
    check_name,
)
from .spatial import make_transform

__all__ = ["ModelBuilder", "chain"]

Array = NDArray[np.float64]


@dataclass
class _BodySpec:
    name: str
    parent: str | None
    joint_name: str
    kind: JointKind
    axis: Array
    T_parent_joint: Array
    T_child_joint: Array
    lower: Array
    upper: Array
    rest: Array
    mass: float
    com: Array


def _vec(value: ArrayLike, n: int, what: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"{what} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ModelError(f"{what} must have {n} entries, got {arr.shape[0]}")
    return arr


def _transform(value: ArrayLike | None, what: str) -> Array:
    if value is None:
        return np.eye(4)
    try:
        T = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"{what} must be a 4x4 transform, got {value!r}") from None
    _check_placement(what, T)
    return T


class ModelBuilder:
    """Collects bodies, joints and sites, then validates and freezes them into a :class:`Model`.

    Example — the lecture's 2-segment arm (Z-up, angles from the z axis, pins along y)::

        b = ModelBuilder("two_link")
        b.add_body("upper", None, "revolute", axis=(0, 1, 0), mass=1.0, com=(0, 0, 0.5))
        b.add_body("lower", "upper", "revolute", axis=(0, 1, 0), origin=(0, 0, 1.0))
        b.add_site("tip", "lower", position=(0, 0, 1.0))
        model = b.build()
    """

    def __init__(self, name: str = "model") -> None:
        self.name = str(name)
        self._bodies: list[_BodySpec] = []
        self._sites: list[tuple[str, str, Array]] = []
        self._planar = False

    def add_body(
        self,
        name: str,
        parent: str | None,
        kind: JointKind | str = JointKind.REVOLUTE,
        *,
        axis: ArrayLike = (0.0, 0.0, 1.0),
        origin: ArrayLike = (0.0, 0.0, 0.0),
        rpy: ArrayLike | None = None,
        T_parent_joint: ArrayLike | None = None,
        T_child_joint: ArrayLike | None = None,
        lower: ArrayLike | float | None = None,
        upper: ArrayLike | float | None = None,
        rest: ArrayLike | float | None = None,
        mass: float = 0.0,
        com: ArrayLike = (0.0, 0.0, 0.0),
        joint_name: str | None = None,
    ) -> ModelBuilder:
        """Add a body hanging from ``parent`` (None = the world) through a joint of ``kind``.

        The inboard placement is ``T_parent_joint`` if given, else built from ``origin`` (xyz in
        the parent frame) and ``rpy`` (URDF roll-pitch-yaw). ``T_child_joint`` (default
        identity) is the joint frame in the new body's coordinates. ``lower``/``upper``/``rest``
        are per DOF of the joint (scalars broadcast); omitted limits are unlimited.
        """
        kind = JointKind.parse(kind)
        check_name("body", name)
        if joint_name is not None:
            check_name("joint", joint_name)
        where = f"body {name!r}"
        if T_parent_joint is None:
            o = _vec(origin, 3, f"{where}: origin")
            r = None if rpy is None else _vec(rpy, 3, f"{where}: rpy")
            if not np.all(np.isfinite(o)) or (r is not None and not np.all(np.isfinite(r))):
                raise ModelError(f"{where}: joint origin / rpy has NaN or inf entries")
            Tp = make_transform(o, r)
            _check_placement(f"{where}: joint origin", Tp)
        else:
            Tp = _transform(T_parent_joint, f"{where}: T_parent_joint")
        Tc = _transform(T_child_joint, f"{where}: T_child_joint")
        ax = _vec(axis, 3, f"{where}: joint axis")
        if kind in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            # scaled by the largest entry first, so [0, 1, -1e308] normalises instead of
            # overflowing to a norm of inf (which made a zero axis and NaN kinematics)
            big = float(np.abs(ax).max()) if np.all(np.isfinite(ax)) else math.nan
            norm = big * float(np.linalg.norm(ax / big)) if big > 0 else 0.0
            if not math.isfinite(norm) or norm < 1e-9:
                raise ModelError(
                    f"{where}: joint axis {ax.tolist()} must be finite and non-zero "
                    "(e.g. (0, 0, 1) for a pin about z)"
                )
            ax = (ax / big) / (norm / big)
        else:
            ax = np.array([0.0, 0.0, 1.0])
        n = kind.dof
        lo = self._per_dof(lower, n, -np.inf, f"{where}: lower limit")
        hi = self._per_dof(upper, n, np.inf, f"{where}: upper limit")
        if rest is None:
            rs = np.clip(np.zeros(n), lo, hi)
            if np.any(np.isnan(rs)):  # a NaN limit: reported as such by _check_dof_values
                rs = np.zeros(n)
        else:
            rs = self._per_dof(rest, n, 0.0, f"{where}: rest value")
        _check_dof_values(where, lo, hi, rs)
        try:
            m = float(mass)
        except (TypeError, ValueError):
            raise ModelError(f"{where}: mass must be a number, got {mass!r}") from None
        c = _vec(com, 3, f"{where}: com")
        _check_inertia(where, m, c)
        self._bodies.append(_BodySpec(name, parent, joint_name or name, kind, ax, Tp, Tc, lo, hi, rs, m, c))
        if len(self._bodies) > MAX_BODIES:
            raise ModelError(f"model {self.name!r} has more than {MAX_BODIES} bodies")
        return self

    def add_site(
        self,
        name: str,
        body: str,
        *,
        position: ArrayLike = (0.0, 0.0, 0.0),
        rpy: ArrayLike | None = None,
        T_body_site: ArrayLike | None = None,
    ) -> ModelBuilder:
        """Add a named point with a frame (an end effector / marker) on ``body``."""
        check_name("site", name)
        if T_body_site is None:
            p = _vec(position, 3, f"site {name!r}: position")
            if not np.all(np.isfinite(p)):
                raise ModelError(f"site {name!r}: position {p.tolist()} must be finite")
            r = None if rpy is None else _vec(rpy, 3, f"site {name!r}: rpy")
            if r is not None and not np.all(np.isfinite(r)):
                raise ModelError(f"site {name!r}: rpy {r.tolist()} must be finite")
            T = make_transform(p, r)
            _check_placement(f"site {name!r}: position", T)
        else:
            T = _transform(T_body_site, f"site {name!r}: T_body_site")
        self._sites.append((name, body, T))
        return self

    def set_planar(self, planar: bool = True) -> ModelBuilder:
        """Mark the model as planar in the x–z plane (a hint for the viewer's 2D view)."""
        self._planar = bool(planar)
        return self

    @staticmethod
    def _per_dof(value: ArrayLike | float | None, n: int, default: float, what: str) -> Array:
        if value is None:
            return np.full(n, default)
        try:
            arr = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError, OverflowError):
            raise ModelError(f"{what} must be a number or {n} numbers, got {value!r}") from None
        if arr.size == 1:
            return np.full(n, float(arr[0]))
        if arr.shape != (n,):
            raise ModelError(f"{what} needs {n} entries (one per DOF), got {arr.size}")
        return arr

    def build(self) -> Model:
        """Validate (names, parents, cycles) and return the immutable :class:`Model`."""
        specs = self._bodies
        if not specs:
            raise ModelError(f"model {self.name!r} has no bodies; add at least one with add_body()")
        by_name: dict[str, int] = {}
        for i, s in enumerate(specs):
            if s.name in by_name:
                raise ModelError(f"duplicate body name {s.name!r}; body names must be unique")
            by_name[s.name] = i
        jnames: set[str] = set()
        for s in specs:
            if s.joint_name in jnames:
                raise ModelError(f"duplicate joint name {s.joint_name!r} (body {s.name!r})")
            jnames.add(s.joint_name)
        for s in specs:
            if s.parent is not None and s.parent not in by_name:
                raise ModelError(
                    f"body {s.name!r}: unknown parent {s.parent!r}; known bodies: "
                    f"{', '.join(sorted(by_name))} (use None for the world)"
                )
            if s.kind == JointKind.FREE and s.parent is not None:
                raise ModelError(f"body {s.name!r}: a free joint may only attach a body to the world")
        # topological order (parents first), detecting cycles
        order: list[int] = []
        state = [0] * len(specs)  # 0 new, 1 visiting, 2 done
        for start in range(len(specs)):
            path: list[int] = []
            i: int | None = start
            while i is not None and state[i] == 0:
                state[i] = 1
                path.append(i)
                p = specs[i].parent
                i = None if p is None else by_name[p]
                if i is not None and state[i] == 1:
                    cyc = " -> ".join(specs[k].name for k in [*path[path.index(i) :], i])
                    raise ModelError(f"the bodies form a cycle ({cyc}); a kinematic tree needs none")
            for k in reversed(path):
                state[k] = 2
                order.append(k)
        specs = [specs[k] for k in order]
        index = {s.name: i for i, s in enumerate(specs)}
        nb = len(specs)
        parent = np.array([-1 if s.parent is None else index[s.parent] for s in specs], dtype=np.int64)
        kinds = np.array([int(s.kind) for s in specs], dtype=np.int64)
        widths = np.array([s.kind.dof for s in specs], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.int64)
        site_names = [n for n, _, _ in self._sites]
        if len(set(site_names)) != len(site_names):
            dup = next(n for n in site_names if site_names.count(n) > 1)
            raise ModelError(f"duplicate site name {dup!r}; site names must be unique")
        site_body = []
        for sname, body, _ in self._sites:
            if body not in index:
                raise ModelError(
                    f"site {sname!r}: unknown body {body!r}; known bodies: {', '.join(sorted(index))}"
                )
            site_body.append(index[body])
        T_sites = np.array([T for _, _, T in self._sites]).reshape(-1, 4, 4)

        def cat(xs):
            return np.concatenate(xs) if xs else np.zeros(0)

        model = Model(
            name=self.name,
            body_names=tuple(s.name for s in specs),
            joint_names=tuple(s.joint_name for s in specs),
            parent=_readonly(parent),
            joint_kind=_readonly(kinds),
            joint_axis=_readonly(np.array([s.axis for s in specs]).reshape(nb, 3)),
            T_parent_joint=_readonly(np.array([s.T_parent_joint for s in specs])),
            T_child_joint=_readonly(np.array([s.T_child_joint for s in specs])),
            q_start=_readonly(starts),
            q_width=_readonly(widths),
            lower=_readonly(cat([s.lower for s in specs])),
            upper=_readonly(cat([s.upper for s in specs])),
            rest=_readonly(cat([s.rest for s in specs])),
            body_mass=_readonly(np.array([s.mass for s in specs])),
            body_com=_readonly(np.array([s.com for s in specs]).reshape(nb, 3)),
            site_names=tuple(site_names),
            site_body=_readonly(np.array(site_body, dtype=np.int64)),
            T_body_site=_readonly(T_sites),
            planar=self._planar,
            _body_index=index,
            _site_index={n: i for i, n in enumerate(site_names)},
            _joint_index={s.joint_name: i for i, s in enumerate(specs)},
        )
        return model


def chain(
    name: str,
    lengths: Sequence[float],
    *,
    axis: ArrayLike = (0.0, 1.0, 0.0),
    lower: float | None = None,
    upper: float | None = None,
    masses: Sequence[float] | None = None,
    site: str = "tip",
) -> Model:
    """A serial chain of revolute joints with links along +z (the lecture's arm generalised).

    Joint i sits at the end of link i−1; every joint turns about ``axis`` (default +y, so the
    chain moves in the x–z plane with angles measured from the z axis). Link masses default to
    the lengths (uniform rods), centred on each link. A site ``site`` marks the tip.
    """
    b = ModelBuilder(name)
    prev: str | None = None
    prev_len = 0.0
    if len(lengths) == 0:
        raise ModelError("chain needs at least one link length")
    for i, length in enumerate(lengths):
        L = float(length)
        if not math.isfinite(L) or L < 0:
            raise ModelError(f"chain {name!r}: link {i} length {length!r} must be finite and >= 0")
        m = L if masses is None else float(masses[i])
        b.add_body(
            f"link{i + 1}",
            prev,
            JointKind.REVOLUTE,
            axis=axis,
            origin=(0.0, 0.0, prev_len),
            lower=lower,
            upper=upper,
            mass=m,
            com=(0.0, 0.0, L / 2),
            joint_name=f"joint{i + 1}",
        )
        prev, prev_len = f"link{i + 1}", L
    assert prev is not None
    b.add_site(site, prev, position=(0.0, 0.0, prev_len))
    ax = np.asarray(axis, dtype=float)
    b.set_planar(
        bool(
            np.allclose(ax / np.linalg.norm(ax), [0, 1, 0])
            or np.allclose(ax / np.linalg.norm(ax), [0, -1, 0])
        )
    )
    return b.build()
