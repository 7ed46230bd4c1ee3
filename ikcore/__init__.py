"""ikcore — the pure-numpy inverse-kinematics core of ikplay.

No OpenGL, no UI: importable and testable on its own. Modules:

* :mod:`ikcore.spatial` — rotations, transforms, the one SO(3) exp / log pair, pose error (the one
  convention)
* :mod:`ikcore.model` — the immutable kinematic tree (a frozen value) and its builder
* :mod:`ikcore.cache` — the one cache of data derived from a model, living and dying with it
* :mod:`ikcore.kinematics` — batched forward kinematics, Jacobians, centre of mass of any tree
  (:mod:`~ikcore.kinematics.tree`), the one compiled serial-chain kernel per (model, site)
  (:mod:`~ikcore.kinematics.chain`) and the planar-chain description (:mod:`~ikcore.kinematics.planar`)
* :mod:`ikcore.presets` — the classroom models built in code (2-link arm, Panda-like arm, ...)
* :mod:`ikcore.errors` — the one exception family (:class:`IkError`)
"""

from .errors import (
    FileFormatError,
    IkError,
    InputError,
    ModelError,
    ShapeError,
    SolverError,
    UnknownNameError,
)
from .kinematics import (
    Kinematics,
    center_of_mass,
    com_jacobian,
    fd_com_jacobian,
    fd_site_jacobian,
    forward_kinematics,
    point_jacobian,
    reach_sphere,
    site_jacobian,
    site_jacobians,
    site_pose_jacobian,
    site_positions,
    site_transforms,
)
from .model import JointKind, Model
from .model_builder import ModelBuilder, chain

__all__ = [
    "FileFormatError",
    "IkError",
    "InputError",
    "JointKind",
    "Kinematics",
    "Model",
    "ModelBuilder",
    "ModelError",
    "ShapeError",
    "SolverError",
    "UnknownNameError",
    "center_of_mass",
    "chain",
    "com_jacobian",
    "fd_com_jacobian",
    "fd_site_jacobian",
    "forward_kinematics",
    "point_jacobian",
    "reach_sphere",
    "site_jacobian",
    "site_jacobians",
    "site_pose_jacobian",
    "site_positions",
    "site_transforms",
]

__version__ = "0.1.0"
