"""Hypothesis strategies: random kinematic trees mixing every joint kind."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from ikcore import JointKind, Model, ModelBuilder

KINDS = [JointKind.REVOLUTE, JointKind.PRISMATIC, JointKind.BALL, JointKind.FIXED]


@st.composite
def random_trees(draw: st.DrawFn, max_bodies: int = 9) -> Model:
    """A random tree: each body picks an earlier parent; every kind appears; optional free root."""
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, max_bodies))
    free_root = draw(st.booleans())
    rng = np.random.default_rng(seed)
    b = ModelBuilder(f"random{seed}")
    names = []
    for i in range(n):
        if i == 0:
            parent = None
            kind = JointKind.FREE if free_root else KINDS[int(rng.integers(len(KINDS)))]
        else:
            parent = names[int(rng.integers(len(names)))]
            kind = KINDS[int(rng.integers(len(KINDS)))]
        axis = rng.normal(size=3)
        b.add_body(
            f"b{i}",
            parent,
            kind,
            axis=axis,
            origin=rng.uniform(-1, 1, 3),
            rpy=rng.uniform(-np.pi, np.pi, 3),
            T_child_joint=_random_transform(rng),
            mass=float(rng.uniform(0.1, 2.0)),
            com=rng.uniform(-0.5, 0.5, 3),
        )
        names.append(f"b{i}")
        b.add_site(f"s{i}", f"b{i}", position=rng.uniform(-1, 1, 3), rpy=rng.uniform(-np.pi, np.pi, 3))
    return b.build()


def _random_transform(rng: np.random.Generator) -> np.ndarray:
    from ikcore.spatial import make_transform

    return make_transform(rng.uniform(-0.5, 0.5, 3), rng.uniform(-np.pi, np.pi, 3))


def random_q(model: Model, seed: int) -> np.ndarray:
    """A random configuration; rotation vectors with angles up to ~2.5 rad (away from 0 too)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, model.nq)
