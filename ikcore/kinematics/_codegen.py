"""The emitter behind :class:`ikcore.kinematics.chain.SerialChain`'s position sweeps (the
analysis' sampled maps, float32 rows of 100,000 configurations): a serial chain's site position
written out as straight-line Python with every constant folded in.

The chain's constant factors (Denavit–Hartenberg twists of 0 or ±90° on the Panda and the UR5)
are mostly signed permutations with one or two non-zero offsets, so most of the arithmetic of a
dense 4×4 product is trivial: here a zero term is dropped and a ±1 factor becomes a copy or a
negation. The emitted functions take ``(q, cos, sin)``: ``q`` indexable by q entry (a list of
Python floats, or an (nq, B) array whose rows are batches, of any float dtype) and ``cos`` /
``sin`` from :mod:`math` or numpy, so the same source serves one configuration (no numpy call at
all) and a struct-of-arrays batch (one element-wise call per line over the batch). Entries that
do not depend on q come back as Python floats (broadcast them).

Constants within 1e-15 of 0 or ±1 are taken as exactly 0 or ±1 (the ``cos(π/2) = 6e-17`` of a DH
twist), a change of ≤ 1e-15 m or rad, far below every tolerance.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["emit_chain"]

_EPS = 1e-15

# A symbolic value is a float (a constant) or a str (the name of a variable in the generated code).
Sym = float | str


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
        self.count += 1
        name = f"{hint}{self.count}"
        self.seen[rhs] = name
        self.lines.append(f"    {name} = {rhs}")
        return name


def _fmt(v: Sym) -> str:
    return v if isinstance(v, str) else repr(float(v))


def _trig(qidx: NDArray[np.int64], revolute: NDArray[np.bool_]) -> list[str]:
    """The lines every function starts with: ``c<i> = cos(q[i])``, ``s<i>`` and ``d<i> = q[i]``."""
    pre: list[str] = []
    for qi, rev in zip(qidx.tolist(), revolute.tolist(), strict=True):
        pre += [f"    c{qi} = cos(q[{qi}])", f"    s{qi} = sin(q[{qi}])"] if rev else [f"    d{qi} = q[{qi}]"]
    return pre


def _rot(em: _Emitter, x: Sym, y: Sym, qi: int) -> tuple[Sym, Sym]:
    """``(x, y)`` of a vector after ``Rz(q_i)``: ``(c x − s y, s x + c y)``."""
    c, s = f"c{qi}", f"s{qi}"
    return em.combine("r", [(1.0, (c, x)), (-1.0, (s, y))]), em.combine("r", [(1.0, (s, x)), (1.0, (c, y))])


def emit_chain(C: NDArray[np.float64], qidx: NDArray[np.int64], revolute: NDArray[np.bool_]) -> str:
    """Source of ``position`` and ``position_approach`` for the chain
    ``T(q) = C_0 · M_1(q) · C_1 ⋯ M_n(q) · C_n`` (``M_k`` = ``Rz(q)`` or ``Tz(q)`` of q entry
    ``qidx[k−1]``): ``position`` → the 3 site coordinates; ``position_approach`` → those and the
    site's z axis. Backward pass from the tip, ``v ← C_{k−1} · (M_k · v)`` on the site origin (and
    direction): a 3-vector per joint instead of a 3×4 frame. (The pose and Jacobian are the
    compiled kernel's, :func:`ikcore.compiled._lm.chain_eval`.)
    """
    n = len(qidx)
    K = [[[_clean(float(C[k, i, j])) for j in range(4)] for i in range(4)] for k in range(n + 1)]
    pre = _trig(qidx, revolute)

    def fn(name: str, body: list[str], values: list[Sym]) -> list[str]:
        used = _names("\n".join(body) + " " + " ".join(map(_fmt, values)))
        head = [ln for ln in pre if ln.split(" = ")[0].strip() in used]
        return [
            f"def {name}(q, cos, sin):",
            *head,
            *body,
            f"    return ({', '.join(map(_fmt, values))},)",
            "",
        ]

    pos_lines, pos_out = _backward(K, qidx, revolute, False)
    app_lines, app_out = _backward(K, qidx, revolute, True)
    src = [*fn("position", pos_lines, pos_out), *fn("position_approach", app_lines, app_out)]
    return "\n".join(src) + "\n"


def _backward(
    K: list[list[list[float]]], qidx: NDArray[np.int64], revolute: NDArray[np.bool_], approach: bool
) -> tuple[list[str], list[Sym]]:
    """Lines and outputs of the backward pass (site origin, and with ``approach`` its z axis)."""
    n = len(qidx)
    eb = _Emitter()
    v: list[Sym] = [K[n][i][3] for i in range(3)]
    a: list[Sym] = [K[n][i][2] for i in range(3)]
    for k in range(n - 1, -1, -1):
        qi = int(qidx[k])
        if revolute[k]:
            v[0], v[1] = _rot(eb, v[0], v[1], qi)
            if approach:
                a[0], a[1] = _rot(eb, a[0], a[1], qi)
        else:
            v[2] = eb.combine("t", [(1.0, (v[2],)), (1.0, (f"d{qi}",))])
        Ck = K[k]
        v = [eb.combine("v", [(Ck[i][l], (v[l],)) for l in range(3)], Ck[i][3]) for i in range(3)]
        if approach:
            a = [eb.combine("a", [(Ck[i][l], (a[l],)) for l in range(3)]) for i in range(3)]
    return eb.lines, (v + a if approach else v)


def _names(text: str) -> set[str]:
    """Every identifier-like token of ``text`` (to keep only the trig lines a function uses)."""
    return set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))


def compile_chain(source: str, label: str) -> dict[str, Any]:
    """Compile the emitted source; returns its namespace (the four functions)."""
    namespace: dict[str, Any] = {}
    exec(compile(source, f"<ikplay chain code: {label}>", "exec"), namespace)
    return namespace
