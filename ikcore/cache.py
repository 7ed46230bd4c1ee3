"""Data derived from a model — kinematic plans, compiled chains, solver layouts — in ONE cache.

A :class:`~ikcore.model.Model` is a frozen value: it has no ``__dict__``, so nothing can be hung
on it. What is computed from a model and worth keeping (the tree plan of
:mod:`ikcore.kinematics.tree`, the :class:`~ikcore.kinematics.chain.SerialChain` of a site, a
solver's row layout for a set of goals, ...) goes through this module only, into one table per
model object, each entry under a name chosen by the module that owns it.

Lifetime and rules:

* keyed by the model *object* (identity, not equality: two equal models have two tables) and
  never keeping it alive: the table is held in the model's one reserved slot (``_derived``) and
  nowhere else, so it lives exactly as long as the model and goes with it. (A global
  weak-keyed dictionary would give the same lifetime, but leak every model whose derived value
  refers back to it — a solver's per-structure context does; here such cycles are collected.)
* a model rebuilt by an edit (``dataclasses.replace``), unpickled or copied is a new object with a
  new, empty table;
* keyed tables that can grow with use (one entry per set of goals) are bounded by their owner
  (cleared past a size it chooses);
* safe under threads: two threads racing on the same entry may both build it, and one of the
  (equal) results is kept for both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from .model import Model

__all__ = ["derived", "derived_table"]

T = TypeVar("T")


def derived(model: Model, name: str, build: Callable[[], T]) -> T:
    """The value ``name`` derived from ``model``: built by ``build()`` on first use, then kept
    for as long as the model object lives."""
    table = model._derived
    try:
        return table[name]
    except KeyError:
        return table.setdefault(name, build())


def derived_table(model: Model, name: str) -> dict[Any, Any]:
    """A dict kept for ``model`` under ``name`` (e.g. site → chain), created empty on first use."""
    table = model._derived
    hit = table.get(name)
    if hit is None:
        hit = table.setdefault(name, {})
    return hit
