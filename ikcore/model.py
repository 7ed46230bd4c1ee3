"""The immutable kinematic tree: bodies, the joints between them, sites, masses and limits.

Structure (struct of arrays, one row per body). Body ``i`` hangs from ``parent[i]`` (−1 = the
world) through its *inboard joint* ``i``; a body may have any number of children, so trees with
several end effectors are natural. The world is implicit; several bodies may hang from it.

Each joint has a placement on its inboard body, ``T_parent_joint`` (the joint frame in the
parent's coordinates; for a body hanging from the world this is the root transform), and a
placement on its outboard body, ``T_child_joint`` (the same joint frame in the child's
coordinates). With ``M(q)`` the joint's own motion, expressed in the joint frame,

    T_parent_child(q) = T_parent_joint · M(q) · T_child_joint⁻¹.

Joint kinds and their motion ``M`` (all in the joint frame; ``a`` = unit axis):

========== ===== =======================================================================
kind       DOF   motion
========== ===== =======================================================================
fixed      0     identity
revolute   1     rotation by q about ``a`` through the joint origin (the lecture's *pin*)
prismatic  1     translation by q along ``a`` (the lecture's *prism*)
ball       3     rotation ``exp([r])`` by the rotation vector r = q (Rodrigues)
free       6     translation t = q[0:3] then rotation ``exp([r])``, r = q[3:6] (floating root)
========== ===== =======================================================================

Configuration layout: ``q`` is a flat float array of length :attr:`Model.nq`; joint ``i`` owns
``q[q_start[i] : q_start[i] + q_width[i]]``, in body order. :attr:`Model.dof_names` names every
entry (``"elbow"``, ``"shoulder.rx"``, ``"base.tx"``...). Rotation vectors are used for ball and
free joints, so the configuration and its tangent space have the same size.

The value and its invariants (validated on construction) live here; :mod:`ikcore.model_builder`
assembles one, body by body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .cache import derived_table
from .errors import InputError, ModelError, ShapeError, unknown_name

__all__ = [
    "MAX_BODIES",
    "MAX_LENGTH",
    "MAX_MASS",
    "MAX_REACH",
    "JointKind",
    "Model",
    "check_name",
]

Array = NDArray[np.float64]

#: Largest tree a model may have (guards against absurd files; 100-link chains are routine).
MAX_BODIES = 10_000

#: Largest coordinate a model may hold (m): every placement / site / centre-of-mass offset, and
#: every finite joint limit and rest value (m for prismatic, rad for revolute entries), lies in
#: ``[-MAX_LENGTH, MAX_LENGTH]``. A 10 000-body chain of such links spans 1e10 m, which float64
#: products still carry with ~1e-6 relative error; 1e100 or 1e308 would overflow to inf / NaN in
#: forward kinematics, the generated chain code or ``random_q``.
MAX_LENGTH = 1e6

#: Heaviest body a model may hold (kg).
MAX_MASS = 1e6

#: Farthest point any valid model can place a site (m): MAX_BODIES bodies, each adding at most
#: two placements (√3·MAX_LENGTH each) and a prismatic travel of MAX_LENGTH, plus the site offset,
#: stay below 4.5e10 m. Goal and camera targets are bounded by this, so a target a model reaches
#: (e.g. the default goal placed at a robot's end effector) can always be saved and read back.
MAX_REACH = 1e11


class JointKind(IntEnum):
    """Kind of a body's inboard joint. The value is stored in :attr:`Model.joint_kind`."""

    FIXED = 0
    REVOLUTE = 1
    PRISMATIC = 2
    BALL = 3
    FREE = 4

    @property
    def dof(self) -> int:
        """Number of configuration entries this kind of joint owns."""
        return _DOF[self]

    @classmethod
    def parse(cls, value: object) -> JointKind:
        """Accept a JointKind, its name (``"revolute"``) or a lecture alias (``"pin"``)."""
        if isinstance(value, JointKind):
            return value
        if isinstance(value, str):
            key = value.strip().lower()
            key = _ALIASES.get(key, key)
            for kind in cls:
                if kind.name.lower() == key:
                    return kind
        valid = [k.name.lower() for k in cls] + sorted(_ALIASES)
        raise ModelError(f"unknown joint kind {value!r}; valid kinds: {', '.join(valid)}")


_DOF = {
    JointKind.FIXED: 0,
    JointKind.REVOLUTE: 1,
    JointKind.PRISMATIC: 1,
    JointKind.BALL: 3,
    JointKind.FREE: 6,
}
_ALIASES = {
    "pin": "revolute",
    "hinge": "revolute",
    "continuous": "revolute",
    "prism": "prismatic",
    "slider": "prismatic",
    "spherical": "ball",
    "floating": "free",
}
_DOF_SUFFIXES = {
    JointKind.BALL: ("rx", "ry", "rz"),
    JointKind.FREE: ("tx", "ty", "tz", "rx", "ry", "rz"),
}


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


def _derived_structure(model: Model) -> dict[str, object]:
    """The structure fields of a model (``init=False`` in :class:`Model`), from its other fields."""
    names: list[str] = []
    for j, jname in enumerate(model.joint_names):
        kind = JointKind(int(model.joint_kind[j]))
        if kind.dof == 1:
            names.append(jname)
        else:
            names.extend(f"{jname}.{s}" for s in _DOF_SUFFIXES.get(kind, ()))
    nb = len(model.body_names)
    dof_joint = np.repeat(np.arange(nb), model.q_width)
    anc = np.zeros((nb, nb), dtype=bool)
    kids: list[list[int]] = [[] for _ in range(nb)]
    for b in range(nb):
        p = int(model.parent[b])
        if p >= 0:
            anc[b] = anc[p]
            kids[p].append(b)
        anc[b, b] = True
    return {
        "dof_names": tuple(names),
        "dof_joint": _readonly(dof_joint),
        "dof_kind": _readonly(model.joint_kind[dof_joint]),
        "ancestors_mask": _readonly(anc),
        "dof_mask": _readonly(anc[:, dof_joint]),
        "children": tuple(tuple(k) for k in kids),
        "limited": _readonly(np.isfinite(model.lower) | np.isfinite(model.upper)),
    }


@dataclass(frozen=True, eq=False, slots=True, weakref_slot=True)
class Model:
    """An immutable, validated kinematic tree. Build one with :class:`ModelBuilder`.

    A frozen value: all arrays are read-only and the object has no ``__dict__`` (nothing can be
    hung on it). The structure derived from the fields (:attr:`dof_joint`, :attr:`dof_mask`, ...)
    is computed once at construction; kernels and plans built from a model (kinematic plans,
    compiled chains, solver layouts) live in its table of :mod:`ikcore.cache`, which lives and
    dies with the object and is never pickled or copied.
    ``nb`` = number of bodies, ``nq`` = configuration size, ``ns`` = number of sites.
    """

    name: str
    body_names: tuple[str, ...]
    """(nb,) unique body names, in topological order (a parent precedes its children)."""
    joint_names: tuple[str, ...]
    """(nb,) unique name of each body's inboard joint."""
    parent: NDArray[np.int64]
    """(nb,) index of each body's parent body, −1 for bodies attached to the world."""
    joint_kind: NDArray[np.int64]
    """(nb,) :class:`JointKind` value of each inboard joint."""
    joint_axis: Array
    """(nb, 3) unit axis in the joint frame (revolute/prismatic; +z for others)."""
    T_parent_joint: Array
    """(nb, 4, 4) inboard placement: joint frame in parent (or world) coordinates."""
    T_child_joint: Array
    """(nb, 4, 4) outboard placement: joint frame in the child body's coordinates."""
    q_start: NDArray[np.int64]
    """(nb,) first index in q of each joint's entries."""
    q_width: NDArray[np.int64]
    """(nb,) number of q entries of each joint (0, 1, 3 or 6)."""
    lower: Array
    """(nq,) lower limits (−inf where unlimited). Radians or metres per entry."""
    upper: Array
    """(nq,) upper limits (+inf where unlimited)."""
    rest: Array
    """(nq,) rest / preferred configuration (also the default start pose)."""
    body_mass: Array
    """(nb,) mass of each body (kg); zero for massless bodies."""
    body_com: Array
    """(nb, 3) centre of mass of each body, in the body's frame."""
    site_names: tuple[str, ...]
    """(ns,) names of sites (end effectors, markers): points with a frame on a body."""
    site_body: NDArray[np.int64]
    """(ns,) body index each site is attached to."""
    T_body_site: Array
    """(ns, 4, 4) site frame in its body's coordinates."""
    planar: bool = False
    """True when every motion stays in the x–z plane (the viewer then offers a 2D view)."""
    _body_index: dict[str, int] = field(default_factory=dict, repr=False)
    _site_index: dict[str, int] = field(default_factory=dict, repr=False)
    _joint_index: dict[str, int] = field(default_factory=dict, repr=False)
    # -- derived structure, computed in __post_init__ from the fields above ------------------------
    dof_names: tuple[str, ...] = field(init=False, repr=False)
    """(nq,) a name for every entry of q."""
    dof_joint: NDArray[np.int64] = field(init=False, repr=False)
    """(nq,) the joint (= body) index owning each q entry."""
    dof_kind: NDArray[np.int64] = field(init=False, repr=False)
    """(nq,) :class:`JointKind` of the joint owning each q entry."""
    ancestors_mask: NDArray[np.bool_] = field(init=False, repr=False)
    """(nb, nb) ``mask[b, j]`` is True when joint j lies on the path world → body b."""
    dof_mask: NDArray[np.bool_] = field(init=False, repr=False)
    """(nb, nq) ``mask[b, k]`` is True when q entry k moves body b."""
    children: tuple[tuple[int, ...], ...] = field(init=False, repr=False)
    """(nb,) children of each body."""
    limited: NDArray[np.bool_] = field(init=False, repr=False)
    """(nq,) True where q has a finite lower or upper limit."""
    _derived: dict[str, object] = field(default_factory=dict, init=False, repr=False, compare=False)
    """the model's table in :mod:`ikcore.cache` (owned by that module; never pickled or copied)."""

    def __post_init__(self) -> None:
        # Every way of making a Model (the builder, a loader, dataclasses.replace after a UI edit)
        # passes here, so a model that exists is finite and within MAX_LENGTH / MAX_MASS.
        _validate_model(self)
        for name, value in _derived_structure(self).items():
            object.__setattr__(self, name, value)

    def __getstate__(self) -> list[object]:
        # the derived table holds compiled code and dies with this object: a copy starts empty
        return [{} if f.name == "_derived" else getattr(self, f.name) for f in fields(self)]

    def __setstate__(self, state: list[object]) -> None:
        for f, value in zip(fields(self), state, strict=True):
            object.__setattr__(self, f.name, value)

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def nb(self) -> int:
        """Number of bodies."""
        return len(self.body_names)

    @property
    def nq(self) -> int:
        """Number of configuration entries (= degrees of freedom)."""
        return int(self.lower.shape[0])

    @property
    def ns(self) -> int:
        """Number of sites."""
        return len(self.site_names)

    @property
    def total_mass(self) -> float:
        """Sum of body masses (kg)."""
        return float(self.body_mass.sum())

    # -- names -----------------------------------------------------------------------------------
    def body_index(self, body: str | int) -> int:
        """Index of a body given its name or index; unknown names list the valid ones."""
        return _lookup(self._body_index, body, "body", self.nb)

    def site_index(self, site: str | int) -> int:
        """Index of a site given its name or index; unknown names list the valid ones."""
        return _lookup(self._site_index, site, "site", self.ns)

    def joint_index(self, joint: str | int) -> int:
        """Index of a joint (= its outboard body) given its name or index."""
        return _lookup(self._joint_index, joint, "joint", self.nb)

    def joint_slice(self, joint: str | int) -> slice:
        """The slice of q owned by a joint."""
        j = self.joint_index(joint)
        s = int(self.q_start[j])
        return slice(s, s + int(self.q_width[j]))

    def kind(self, joint: str | int) -> JointKind:
        """The :class:`JointKind` of a joint."""
        return JointKind(int(self.joint_kind[self.joint_index(joint)]))

    # -- q helpers ---------------------------------------------------------------------------------
    def check_q(self, q: ArrayLike, name: str = "q") -> Array:
        """Return ``q`` as a float array of shape (nq,) or (B, nq); reject wrong shapes and NaN."""
        arr = np.asarray(q, dtype=float)
        if arr.ndim == 1 and arr.shape[0] == self.nq and math.isfinite(sum(arr.tolist())):
            # the common case, in Python floats (a numpy sum costs ~1 µs more): a finite sum has
            # no NaN / inf entry (finite entries whose sum overflows take the full test below)
            return arr
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.nq:
            raise ShapeError(
                f"{name} has shape {arr.shape}; model {self.name!r} needs ({self.nq},) or "
                f"(B, {self.nq}) — entries: {', '.join(self.dof_names) or '(none)'}"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            k = int(bad[-1])
            raise InputError(f"{name}[{', '.join(map(str, bad))}] ({self.dof_names[k]}) is not finite")
        return arr

    def clip_to_limits(self, q: ArrayLike) -> Array:
        """``q`` clipped into [lower, upper] (a new array)."""
        return np.clip(np.asarray(q, dtype=float), self.lower, self.upper)

    def within_limits(self, q: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """True (per configuration) when every entry lies within its limits (± tol)."""
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)

    def random_q(self, rng: np.random.Generator, size: int | None = None, span: float = math.pi) -> Array:
        """Uniform random configurations within limits; unlimited entries in [−span, span]."""
        bounds = derived_table(self, "random_q_bounds")  # (per span: every restart draws)
        hit = bounds.get(span)
        if hit is None:
            lo = np.where(np.isfinite(self.lower), self.lower, -span)
            hi = np.where(np.isfinite(self.upper), self.upper, span)
            hit = bounds[span] = (lo, hi - lo)
            for a in hit:
                a.flags.writeable = False
        lo, width = hit
        shape = (self.nq,) if size is None else (size, self.nq)
        # = rng.uniform(lo, hi, shape), the same numbers (uniform computes lo + (hi − lo)·u from
        # the same doubles), without its broadcasting path (~40 µs a call; restarts draw often)
        return lo + width * rng.random(shape)

    def summary(self) -> str:
        """One line: name, bodies, DOF, sites."""
        return f"{self.name}: {self.nb} bodies, {self.nq} DOF, {self.ns} sites"


def _lookup(index: dict[str, int], key: str | int, kind: str, n: int) -> int:
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        if 0 <= int(key) < n:
            return int(key)
        raise unknown_name(kind, key, index)
    try:
        return index[key]  # type: ignore[index]
    except (KeyError, TypeError):
        raise unknown_name(kind, key, index) from None


def check_name(kind: str, name: object) -> str:
    """``name`` as a valid name of a ``kind`` (body, joint, site, model): a non-empty string of
    valid Unicode (no lone surrogates such as ``"\\ud800"``, which cannot be printed, drawn by
    ImGui or saved as UTF-8). Raises :class:`ModelError`."""
    if not isinstance(name, str) or not name:
        raise ModelError(f"{kind} name must be a non-empty string, got {name!r}")
    bad = next((c for c in name if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:  # NUL broke compile() of the generated chain code; newlines break labels
        raise ModelError(f"{kind} name {name!r} holds the control character {bad!r}; use printable text")
    try:
        name.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ModelError(
            f"{kind} name {name!r} is not valid Unicode (a lone surrogate at character {exc.start}); "
            "use printable UTF-8 text"
        ) from None
    return name


def _fmt(a: ArrayLike) -> str:
    return str(np.asarray(a, dtype=float).reshape(-1).tolist())


_I3 = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def _check_placement(what: str, T: Array) -> None:
    """A 4x4 rigid transform with finite entries and a translation within ±MAX_LENGTH m."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ModelError(f"{what} must be a 4x4 transform, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise ModelError(f"{what} has non-finite entries (NaN or inf)")
    if np.abs(T[:3, 3]).max() > MAX_LENGTH:
        raise ModelError(
            f"{what} translation {_fmt(T[:3, 3])} m is out of range: each coordinate must lie "
            f"within ±{MAX_LENGTH:g} m"
        )
    R = T[:3, :3]
    # (a plain max-abs test: np.allclose costs ~10x more, and models are built body by body)
    if np.abs(R).max() > 1.0 + 1e-6 or np.abs(R @ R.T - _I3).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ModelError(f"{what} rotation part is not a proper rotation (orthonormal, det +1)")
    if not np.array_equal(T[3], _LAST_ROW) and np.abs(T[3] - _LAST_ROW).max() > 1e-8:
        raise ModelError(f"{what} last row must be [0, 0, 0, 1]")


def _check_dof_values(where: str, lo: Array, hi: Array, rest: Array) -> None:
    """Limits (NaN refused, ±inf = unlimited, finite ones within ±MAX_LENGTH, lower ≤ upper) and
    a finite rest value inside them. (Plain floats: a joint has at most 6 entries, and numpy's
    per-call cost would dominate building a 10 000-body model.)"""
    los, his, rs = lo.tolist(), hi.tolist(), rest.tolist()
    for what, a, vals in (("lower limit", lo, los), ("upper limit", hi, his)):
        for v in vals:
            if math.isnan(v):
                raise ModelError(f"{where}: {what} {_fmt(a)} must not be NaN (use ±inf for unlimited)")
            if math.isfinite(v) and abs(v) > MAX_LENGTH:
                raise ModelError(
                    f"{where}: {what} {_fmt(a)} is out of range: a finite limit must lie within "
                    f"±{MAX_LENGTH:g} (m or rad); leave it out (null) for an unlimited joint"
                )
    if any(lv > hv for lv, hv in zip(los, his, strict=True)):
        raise ModelError(f"{where}: lower limit {_fmt(lo)} exceeds upper limit {_fmt(hi)}")
    if not all(math.isfinite(v) and abs(v) <= MAX_LENGTH for v in rs):
        raise ModelError(f"{where}: rest value {_fmt(rest)} must be finite and within ±{MAX_LENGTH:g}")
    if any(r < lv - 1e-9 or r > hv + 1e-9 for r, lv, hv in zip(rs, los, his, strict=True)):
        raise ModelError(f"{where}: rest value {_fmt(rest)} lies outside [{_fmt(lo)}, {_fmt(hi)}]")


def _check_inertia(where: str, mass: float, com: Array) -> None:
    if not (math.isfinite(mass) and 0.0 <= mass <= MAX_MASS):
        raise ModelError(f"{where}: mass {mass!r} kg must be finite, >= 0 and at most {MAX_MASS:g} kg")
    if not all(math.isfinite(v) and abs(v) <= MAX_LENGTH for v in np.asarray(com, dtype=float).tolist()):
        raise ModelError(f"{where}: com {_fmt(com)} m must be finite and within ±{MAX_LENGTH:g} m")


def _validate_model(m: Model) -> None:
    """Check a whole model (called by its constructor): names, shapes, finite and bounded numbers.

    The common, valid case is a handful of vectorised tests; the per-body checks only run to name
    the first offending body, joint or site in the :class:`ModelError`.
    """
    check_name("model", m.name)
    nb, ns = len(m.body_names), len(m.site_names)
    for kind, names in (("body", m.body_names), ("joint", m.joint_names), ("site", m.site_names)):
        for n in names:
            check_name(kind, n)
    shapes = {
        "joint_names": (len(m.joint_names), nb),
        "parent": (m.parent.shape, (nb,)),
        "joint_kind": (m.joint_kind.shape, (nb,)),
        "joint_axis": (m.joint_axis.shape, (nb, 3)),
        "T_parent_joint": (m.T_parent_joint.shape, (nb, 4, 4)),
        "T_child_joint": (m.T_child_joint.shape, (nb, 4, 4)),
        "q_width": (m.q_width.shape, (nb,)),
        "body_mass": (m.body_mass.shape, (nb,)),
        "body_com": (m.body_com.shape, (nb, 3)),
        "site_body": (m.site_body.shape, (ns,)),
        "T_body_site": (m.T_body_site.shape, (ns, 4, 4)),
        "upper": (m.upper.shape, m.lower.shape),
        "rest": (m.rest.shape, m.lower.shape),
    }
    for key, (got, want) in shapes.items():
        if got != want:
            raise ModelError(f"model {m.name!r}: {key} has shape {got}, expected {want}")
    if int(np.sum(m.q_width)) != m.lower.shape[0]:
        raise ModelError(
            f"model {m.name!r}: q_width sums to {int(np.sum(m.q_width))}, not nq = {m.lower.shape[0]}"
        )

    def placement_ok(T: Array) -> bool:
        return bool(np.all(np.isfinite(T)) and np.all(np.abs(T[..., :3, 3]) <= MAX_LENGTH))

    lo, hi, rest = m.lower, m.upper, m.rest
    dof_ok = bool(
        not np.any(np.isnan(lo) | np.isnan(hi))
        and np.all(np.abs(lo[np.isfinite(lo)]) <= MAX_LENGTH)
        and np.all(np.abs(hi[np.isfinite(hi)]) <= MAX_LENGTH)
        and np.all(lo <= hi)
        and np.all(np.isfinite(rest))
        and np.all(np.abs(rest) <= MAX_LENGTH)
        and np.all((rest >= lo - 1e-9) & (rest <= hi + 1e-9))
    )
    axis_norm = np.linalg.norm(m.joint_axis, axis=1) if nb else np.zeros(0)
    body_ok = (
        placement_ok(m.T_parent_joint)
        and placement_ok(m.T_child_joint)
        and bool(np.all(np.abs(axis_norm - 1.0) <= 1e-6))
        and bool(np.all(np.isfinite(m.body_mass) & (m.body_mass >= 0) & (m.body_mass <= MAX_MASS)))
        and bool(np.all(np.isfinite(m.body_com)) and np.all(np.abs(m.body_com) <= MAX_LENGTH))
    )
    if not (dof_ok and body_ok):
        for i in range(nb):
            where = f"body {m.body_names[i]!r} (joint {m.joint_names[i]!r})"
            _check_placement(f"{where}: T_parent_joint", m.T_parent_joint[i])
            _check_placement(f"{where}: T_child_joint", m.T_child_joint[i])
            if not abs(float(np.linalg.norm(m.joint_axis[i])) - 1.0) <= 1e-6:
                raise ModelError(f"{where}: joint axis {_fmt(m.joint_axis[i])} must be a finite unit vector")
            s = slice(int(m.q_start[i]), int(m.q_start[i] + m.q_width[i]))
            _check_dof_values(where, lo[s], hi[s], rest[s])
            _check_inertia(where, float(m.body_mass[i]), m.body_com[i])
    if ns and not placement_ok(m.T_body_site):
        for k in range(ns):
            _check_placement(f"site {m.site_names[k]!r}: T_body_site", m.T_body_site[k])
