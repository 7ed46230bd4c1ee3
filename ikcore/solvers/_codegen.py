"""Straight-line code for one site's pose and Jacobian, specialised to a serial chain.

:mod:`ikcore.solvers._fast` evaluates the chain with a handful of batched 4×4 products. For one
configuration those products cost a microsecond of numpy overhead each, and for 10,000
configurations numpy's batched 4×4 matmul costs ~90 ns per product; both are far from the
arithmetic a 7-DOF arm really needs. Most of that arithmetic is trivial: the Panda's and the UR5's
constant link factors (Denavit–Hartenberg twists of 0 or ±90°) are signed permutations with one or
two non-zero offsets. This module writes the chain out as Python source with every constant folded
in — a zero term is dropped, a ±1 factor becomes a copy or a negation — and compiles it once per
(model, site). The same source runs on

* Python floats (one configuration: no numpy call at all inside the kinematics), and
* numpy arrays of shape (B,) — a struct-of-arrays batch, where every line is one element-wise
  operation over the batch (~0.7 ns per element here).

Maths (the same as :mod:`ikcore.solvers._fast`): along the path world → site, with ``A_0`` the
first joint's placement and ``F_k`` the constant factor after joint k (the joint's outboard
placement times the next joint's inboard placement, or the site placement after the last body),

    X ← A_0;  for each path joint k:  (z_k, o_k) ← (X[:, 2], X[:, 3]);
              X ← X · M_k(q_k) · F_k,

where ``M_k`` is ``Rz(q)`` (revolute), ``Tz(q)`` (prismatic) or the identity (fixed); every joint
axis is the local +z of its frame. The site pose is the final X; the world Jacobian column of a
revolute joint is ``[z_k × (p − o_k); z_k]``, of a prismatic joint ``[z_k; 0]`` (rows ``[v; ω]``,
m/rad and rad/rad). Constants within 1e-15 of 0 or ±1 are taken as exactly 0 or ±1 (the
``cos(π/2) = 6e-17`` of a DH twist), a change of ≤ 1e-15 m or rad, far below every tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model import Model
from ._fast import ChainKernel, _factors, chain_kernel

__all__ = ["ChainCode", "chain_code"]

_EPS = 1e-15

# A symbolic value is a float (a constant) or a str (the name of a variable in the generated code).
Sym = float | str
# A term of a sum: a coefficient times a product of variables.
Term = tuple[float, tuple[str, ...]]


@dataclass(frozen=True, eq=False)
class ChainCode:
    """Compiled pose / Jacobian code of one site (see the module docstring). Immutable.

    ``pose_jac(q, cos, sin)`` returns ``12 + 6·nq`` values: the site rotation R row by row (9),
    its position p (3), then the Jacobian row by row (``6 × nq``, rows ``[v; ω]``). ``pose`` returns
    the first 12 only. ``q`` is indexable by joint (a list of floats, or an (nq, B) array whose rows
    are batches); ``cos`` / ``sin`` are ``math.cos`` / ``math.sin`` or ``np.cos`` / ``np.sin``.
    Entries that do not depend on q come back as Python floats (broadcast them).
    """

    nq: int
    pose_jac: Callable[..., tuple[Any, ...]]
    pose: Callable[..., tuple[Any, ...]]
    source: str
    operations: int
    """arithmetic operations in ``pose_jac`` (for the docs / benchmark)."""

    def __reduce__(self) -> tuple[Any, tuple[int, str, int]]:
        # compiled functions do not pickle (a model crosses to a user solver's worker process
        # with its caches): rebuild from the source; the one-entry kinematics cache is dropped
        return _from_source, (self.nq, self.source, self.operations)


def _compile(source: str, name: str) -> dict[str, Any]:
    namespace: dict[str, Any] = {}
    exec(compile(source, name, "exec"), namespace)
    return namespace


def _from_source(nq: int, source: str, operations: int) -> ChainCode:
    ns = _compile(source, "<ikplay chain code (unpickled)>")
    return ChainCode(nq=nq, pose_jac=ns["pose_jac"], pose=ns["pose"], source=source, operations=operations)


def chain_code(model: Model, site: int) -> ChainCode | None:
    """The compiled code for ``site`` of ``model``, or None when its path has ball / free joints.

    Cached on the (immutable) model.
    """
    cache = model.__dict__.setdefault("_solver_chain_code", {})
    if site in cache:
        return cache[site]
    kernel = chain_kernel(model, site)
    code = None if kernel is None else _generate(model, site, kernel)
    cache[site] = code
    return code


# -- the emitter -------------------------------------------------------------------------------------------


def _clean(v: float) -> float:
    if abs(v) < _EPS:
        return 0.0
    if abs(v - 1.0) < _EPS:
        return 1.0
    if abs(v + 1.0) < _EPS:
        return -1.0
    return float(v)


class _Emitter:
    """Collects assignments ``name = sum of coef·product`` with constants folded."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.count = 0
        self.ops = 0
        self.seen: dict[str, str] = {}  # right-hand side → variable (common subexpressions)

    def new(self, hint: str) -> str:
        self.count += 1
        return f"{hint}{self.count}"

    def combine(self, hint: str, terms: list[tuple[float, tuple[Sym, ...]]], const: float = 0.0) -> Sym:
        """Emit ``Σ coef · Π factors + const`` (constant factors folded into the coefficient);
        returns the constant, an existing variable (a plain copy), or a new variable."""
        merged: dict[tuple[str, ...], float] = {}
        c0 = const
        for coef, factors in terms:
            k = coef
            names: list[str] = []
            for f in factors:
                if isinstance(f, str):
                    if f.startswith("-"):  # a negated variable (see below)
                        k = -k
                        f = f[1:]
                    names.append(f)
                else:
                    k *= f
            k = _clean(k) if abs(k) < 1.5 else k
            if k == 0.0:
                continue
            if not names:
                c0 += k
                continue
            key = tuple(sorted(names))
            merged[key] = merged.get(key, 0.0) + k
        c0 = _clean(c0)
        parts = [(k, n) for n, k in merged.items() if _clean(k) != 0.0]
        if not parts:
            return c0
        if len(parts) == 1 and c0 == 0.0 and abs(_clean(parts[0][0])) == 1.0 and len(parts[0][1]) == 1:
            # a copy, or a negation kept symbolic as "-name" (folded into the next use)
            return parts[0][1][0] if _clean(parts[0][0]) == 1.0 else "-" + parts[0][1][0]
        out = []
        ops = 0
        for i, (k, names) in enumerate(parts):
            k = _clean(k)
            prod = "*".join(names)
            if k == 1.0:
                s = prod
            elif k == -1.0:
                s = "-" + prod
            else:
                s = f"{k!r}*{prod}"
                ops += 1
            ops += len(names) - 1
            if i:
                s = (" - " + s[1:]) if s.startswith("-") else (" + " + s)
                ops += 1
            out.append(s)
        if c0 != 0.0:
            out.append(f" + {c0!r}" if c0 > 0 else f" - {-c0!r}")
            ops += 1
        rhs = "".join(out)
        if rhs in self.seen:
            return self.seen[rhs]
        self.ops += max(ops, 1)  # a lone negation costs one operation too
        name = self.new(hint)
        self.seen[rhs] = name
        self.lines.append(f"    {name} = {rhs}")
        return name


def _generate(model: Model, site: int, kernel: ChainKernel) -> ChainCode:
    A, Bm = _factors(model)
    body = int(model.site_body[site])
    path: list[int] = []
    b = body
    while b >= 0:
        path.append(b)
        b = int(model.parent[b])
    path.reverse()
    n = len(path)
    em = _Emitter()
    pre: list[str] = []
    A0 = A[path[0]]
    X: list[list[Sym]] = [[_clean(float(A0[i, j])) for j in range(4)] for i in range(3)]
    frames: list[tuple[int, int, list[Sym], list[Sym]]] = []  # (q index, kind, z, o)
    for k, bk in enumerate(path):
        kind = kernel.kinds[k]
        qi = int(kernel.qidx[k])
        if kind:
            frames.append((qi, kind, [X[i][2] for i in range(3)], [X[i][3] for i in range(3)]))
        if kind == 1:  # X · Rz(q): columns 0 and 1 mix
            c, s = f"c{qi}", f"s{qi}"
            if f"    {c} = cos(q[{qi}])" not in pre:
                pre += [f"    {c} = cos(q[{qi}])", f"    {s} = sin(q[{qi}])"]
            for i in range(3):
                x0, x1 = X[i][0], X[i][1]
                X[i][0] = em.combine("r", [(1.0, (c, x0)), (1.0, (s, x1))])
                X[i][1] = em.combine("r", [(1.0, (c, x1)), (-1.0, (s, x0))])
        elif kind == 2:  # X · Tz(d): the origin moves along column 2
            d = f"q[{qi}]"
            dn = f"d{qi}"
            if f"    {dn} = {d}" not in pre:
                pre.append(f"    {dn} = {d}")
            for i in range(3):
                X[i][3] = em.combine("t", [(1.0, (X[i][3],)), (1.0, (dn, X[i][2]))])
        F = Bm[bk] @ (A[path[k + 1]] if k + 1 < n else model.T_body_site[site])
        Fc = [[_clean(float(F[i, j])) for j in range(4)] for i in range(4)]
        nX: list[list[Sym]] = [[0.0] * 4 for _ in range(3)]
        for i in range(3):
            for j in range(4):
                terms = [(Fc[l][j], (X[i][l],)) for l in range(3)]
                if j == 3:
                    terms.append((1.0, (X[i][3],)))
                nX[i][j] = em.combine("x", terms)
        X = nX
    p = [X[i][3] for i in range(3)]
    outs: list[Sym] = [X[i][j] for i in range(3) for j in range(3)] + p
    pose_lines = list(em.lines)
    J: list[list[Sym]] = [[0.0] * model.nq for _ in range(6)]
    for qi, kind, z, o in frames:
        if kind == 2:
            for r in range(3):
                J[r][qi] = z[r]
            continue
        dv = [em.combine("d", [(1.0, (p[r],)), (-1.0, (o[r],))]) for r in range(3)]
        for r, (a, bb) in enumerate(((1, 2), (2, 0), (0, 1))):
            J[r][qi] = em.combine("j", [(1.0, (z[a], dv[bb])), (-1.0, (z[bb], dv[a]))])
        for r in range(3):
            J[3 + r][qi] = z[r]
    outs_j = outs + [J[r][c] for r in range(6) for c in range(model.nq)]

    def fmt(v: Sym) -> str:
        return v if isinstance(v, str) else repr(float(v))

    uses = {int(kernel.qidx[k]) for k in range(n) if kernel.kinds[k]}
    pre_pose = [ln for ln in pre if any(f"q[{qi}]" in ln for qi in uses)]
    src_pj = [
        "def pose_jac(q, cos, sin):",
        *pre_pose,
        *em.lines,
        f"    return ({', '.join(map(fmt, outs_j))},)",
    ]
    src_p = ["def pose(q, cos, sin):", *pre_pose, *pose_lines, f"    return ({', '.join(map(fmt, outs))},)"]
    source = "\n".join(src_pj) + "\n\n\n" + "\n".join(src_p) + "\n"
    namespace = _compile(source, f"<ikplay chain code: {model.name or 'model'} site {site}>")
    return ChainCode(
        nq=model.nq,
        pose_jac=namespace["pose_jac"],
        pose=namespace["pose"],
        source=source,
        operations=em.ops,
    )


def evaluate_floats(code: ChainCode, q: Any) -> tuple[np.ndarray, np.ndarray]:
    """Site transform (4, 4) and Jacobian (6, nq) of one configuration (for tests and tools)."""
    v = code.pose_jac([float(x) for x in q], math.cos, math.sin)
    T = np.eye(4)
    T[:3, :3] = np.array(v[:9]).reshape(3, 3)
    T[:3, 3] = v[9:12]
    return T, np.array(v[12:], dtype=float).reshape(6, code.nq)


def evaluate_batch(code: ChainCode, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Site transforms (B, 4, 4) and Jacobians (B, 6, nq) of configurations Q (B, nq)."""
    B = Q.shape[0]
    v = code.pose_jac(np.ascontiguousarray(Q.T), np.cos, np.sin)
    out = np.empty((12 + 6 * code.nq, B))
    for i, x in enumerate(v):
        out[i] = x
    T = np.zeros((B, 4, 4))
    T[:, :3, :3] = out[:9].T.reshape(B, 3, 3)
    T[:, :3, 3] = out[9:12].T
    T[:, 3, 3] = 1.0
    return T, out[12:].T.reshape(B, 6, code.nq)
