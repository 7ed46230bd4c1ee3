"""One characteristic length per model (m), so glyphs — target spheres, frames, trails, the
formula overlay's columns, the timeline's path — have a size that suits a 30 cm arm and a
humanoid alike. Computed once per model (:func:`ikcore.cache.derived`)."""

from __future__ import annotations

import numpy as np

from ikcore import Model, forward_kinematics, site_transforms
from ikcore.cache import derived


def model_scale(model: Model) -> float:
    """A characteristic length (m): the rest pose's extent divided by a few, for glyph sizes."""
    return derived(model, "view_scale", lambda: _model_scale(model))


def _model_scale(model: Model) -> float:
    kin = forward_kinematics(model, model.rest)
    pts = kin.T_world_frame[:, :3, 3]
    if model.ns:
        pts = np.concatenate([pts, site_transforms(model, kin)[:, :3, 3]])
    extent = float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1))) if len(pts) > 1 else 1.0
    return max(extent, 0.05)
