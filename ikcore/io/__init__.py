"""Files: scene files (versioned JSON), URDF and DH import, the shipped presets, ``ikplay check``.

Every loader is a pure function: it returns new objects or raises an
:class:`~ikcore.errors.IkError` subclass (a :class:`~ikcore.errors.FileFormatError` for bad
files) naming the file and the place — ``file:line`` for XML and text tables, a JSON path such
as ``scene.json: $.model.bodies[3].joint.axis`` for JSON.

Other JSON formats built on these files (the app's lesson files) use the same located-problem
helpers: :class:`Problems` (collects every problem with its place, then raises one
:class:`FileProblemsError`), :func:`read_text` / :func:`parse_json` (size- and depth-bounded
reading), :func:`tree_problem`, :func:`problems_of` and :func:`check_camera`.

Modules: :mod:`~ikcore.io.scene` (the :class:`Scene` and its round trip),
:mod:`~ikcore.io.scene_model` (its ``model`` entry), :mod:`~ikcore.io.scene_fields` (goals,
solver, settings, camera), :mod:`~ikcore.io.opening` (any file a user opens, the presets),
:mod:`~ikcore.io.urdf` (URDF → model) with :mod:`~ikcore.io.visuals` and
:mod:`~ikcore.io.end_effector`, :mod:`~ikcore.io.srdf`, :mod:`~ikcore.io.dh_file`,
:mod:`~ikcore.io.meshes`, :mod:`~ikcore.io.check`; the shared helpers ``_problems`` (located
problems), ``_reading`` (safe text and strict JSON), ``_writing`` (canonical JSON, atomic
writes) and ``_xml`` (the safe line-numbered XML parse).
"""

from ._problems import FileProblemsError, Problems, problems_of, tree_problem
from ._reading import MAX_FILE_BYTES, parse_json, read_text
from .check import check_file
from .dh_file import dh_from_dict, dh_from_text, dh_to_dict, load_dh
from .opening import file_kind, list_presets, open_file, preset_path
from .scene import SCENE_VERSION, Scene, load_scene, migrate, save_scene, scene_from_dict, scene_to_dict
from .scene_fields import check_camera
from .scene_model import PRESET_MODELS, model_from_dict, model_to_dict
from .urdf import MimicJoint, UrdfImport, apply_mimic, import_urdf, load_urdf
from .visuals import UrdfGeometry

__all__ = [
    "MAX_FILE_BYTES",
    "PRESET_MODELS",
    "SCENE_VERSION",
    "FileProblemsError",
    "MimicJoint",
    "Problems",
    "Scene",
    "UrdfGeometry",
    "UrdfImport",
    "apply_mimic",
    "check_camera",
    "check_file",
    "dh_from_dict",
    "dh_from_text",
    "dh_to_dict",
    "file_kind",
    "import_urdf",
    "list_presets",
    "load_dh",
    "load_scene",
    "load_urdf",
    "migrate",
    "model_from_dict",
    "model_to_dict",
    "open_file",
    "parse_json",
    "preset_path",
    "problems_of",
    "read_text",
    "save_scene",
    "scene_from_dict",
    "scene_to_dict",
    "tree_problem",
]
