"""Mesh files → numpy arrays for drawing: a robot's visual meshes, simplified to a triangle budget.

:func:`load_mesh` reads one file (STL, OBJ, PLY, OFF, GLB through :mod:`trimesh`; COLLADA ``.dae``
through :mod:`collada`, pycollada) into a :class:`MeshData` — vertices, crease-angle normals,
per-vertex colours from the file's materials (when it has any) and triangle indices, float32 /
uint32 — cached per file (path, size and modification time) and triangle budget.
:func:`load_visuals` does it for every shape of a :class:`~ikcore.io.visuals.RobotVisuals` (boxes,
cylinders and spheres become unit meshes scaled by the shape's transform) and says, in one line,
which links could not be drawn (a missing or unreadable file: those links fall back to capsules).
Nothing is ever fetched from the network and no error escapes: every failure is a line of text.

**Simplification.** A file with more than ``max_triangles`` triangles (default
:data:`MESH_TRIANGLE_BUDGET` = 20,000) is simplified at load by *vertex clustering*: vertices are
snapped to a cubic grid, each occupied cell becomes one vertex (the mean of its vertices), and
triangles whose corners fall into fewer than three cells (or repeat another) are dropped. The
cell size is found by bisection (on its logarithm, 16 steps) as the smallest that meets the
budget. A robot's meshes share :data:`ROBOT_TRIANGLE_BUDGET` = 120,000 triangles by default
(each drawn instance counts; the viewer's 3D view passes 20,000): over it, every file's budget
is scaled down in proportion. Vertex clustering
needs nothing but numpy (trimesh's quadric decimation needs the extra package
``fast-simplification``), keeps silhouettes, and is fast (≈ 10 ms for 100k triangles); it rounds
small features away first, which is what the frame budget asks of a far-away link.

**Normals.** The shading normal of a triangle's corner is the area-weighted mean of the normals
of the triangles around that vertex that meet it at less than :data:`CREASE_ANGLE_DEG` (30°),
so curved surfaces look smooth and machined edges stay sharp (corners with different normals
become separate vertices).
"""

from __future__ import annotations

import logging
import math
import os
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError
from .visuals import RobotVisuals, UrdfGeometry

__all__ = [
    "CREASE_ANGLE_DEG",
    "MAX_MESH_BYTES",
    "MESH_TRIANGLE_BUDGET",
    "ROBOT_TRIANGLE_BUDGET",
    "LinkMesh",
    "LoadedVisuals",
    "MeshData",
    "MeshLoadError",
    "cluster_vertices",
    "crease_normals",
    "file_triangles",
    "load_mesh",
    "load_visuals",
    "merge_positions",
    "primitive_mesh",
]

F32 = NDArray[np.float32]
Array = NDArray[np.float64]

MESH_TRIANGLE_BUDGET = 20_000
"""triangles one mesh file keeps at most (more are simplified away at load)."""
ROBOT_TRIANGLE_BUDGET = 120_000
"""triangles all of one robot's mesh instances keep at most. Measured on llvmpipe at 1280×720
(3D view alone, a loaded 2-core machine): the Panda's visual COLLADA meshes cost ~1.1 µs per
triangle there — 120,000 triangles 171 ms, 40,000 triangles 48 ms, the 2,364 collision
triangles 25 ms (the skeleton 20–28 ms). 40,000 (with 10,000 per file) kept the COLLADA Panda's
look but tore holes in Talos's torso and head (vertex clustering that coarse drops too many
triangles), so the budget stays at 120,000: a heavy robot costs frame rate on llvmpipe rather
than its looks; its ghosts are skeletons (:data:`app.view.scene_view.GHOST_MESH_TRIANGLES`).
This is the loader's default; the viewer's 3D view asks for less
(:data:`app.view.scene_view.VIEW_TRIANGLE_BUDGET`, 20,000: Talos at 20,216 triangles)."""
CREASE_ANGLE_DEG = 30.0
"""triangles meeting at more than this angle keep a sharp edge between them."""
MAX_MESH_BYTES = 64 * 2**20
"""larger mesh files are not read (the link is drawn as capsules)."""
_CACHE_FILES = 256


class MeshLoadError(FileFormatError):
    """A mesh file is missing, too large, or cannot be read as a triangle mesh."""


@dataclass(frozen=True, eq=False)
class MeshData:
    """One triangle mesh in its own frame (metres as in the file; the URDF scale is not applied).

    Attributes:
        vertices: (V, 3) float32 positions.
        normals: (V, 3) float32 unit shading normals.
        colors: (V, 4) float32 sRGB + alpha from the file's materials, or None when it has none.
        indices: (T, 3) uint32, counter-clockwise seen from outside.
        source: the file (or ``"<box>"`` ... for a primitive).
        file_triangles: triangles in the file, before simplification.
    """

    vertices: F32
    normals: F32
    colors: F32 | None
    indices: NDArray[np.uint32]
    source: str
    file_triangles: int

    @property
    def triangles(self) -> int:
        """Triangles kept."""
        return len(self.indices)

    @property
    def centre(self) -> Array:
        """(3,) the centre of the vertices' bounding box."""
        if not len(self.vertices):
            return np.zeros(3)
        v = self.vertices.astype(np.float64)
        return 0.5 * (v.min(axis=0) + v.max(axis=0))

    @property
    def radius(self) -> float:
        """Radius of the bounding sphere about :attr:`centre` (m)."""
        if not len(self.vertices):
            return 0.0
        return float(np.linalg.norm(self.vertices.astype(np.float64) - self.centre, axis=1).max())


# ---- geometry helpers ----------------------------------------------------------------------------
def cluster_vertices(
    vertices: NDArray[np.floating], faces: NDArray[np.integer], cell: float
) -> tuple[Array, NDArray[np.int64], NDArray[np.int64]]:
    """Vertex clustering on a grid of ``cell`` metres.

    Returns ``(vertices (V', 3), faces (T', 3), face_of)`` where ``face_of`` (T',) is the input
    triangle each kept one came from. Triangles collapsed to a line or a point, and repeats of a
    triangle already kept (same corners in the same winding, any rotation), are dropped. The same
    corners in the opposite winding are the other side of a sheet and stay: a thin wall
    collapsed to one sheet is seen from both sides (with back faces culled, keeping one side
    only tore holes in Talos's torso and head).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    ijk = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]  # one int per cell (1-D unique is fast)
    _, cell_of, counts = np.unique(key, return_inverse=True, return_counts=True)
    centre = np.zeros((len(counts), 3))
    np.add.at(centre, cell_of, v)
    centre /= counts[:, None]
    g = cell_of[f]
    ok = (g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])
    idx = np.flatnonzero(ok)
    g = g[ok]
    r = np.argmin(g, axis=1)  # rotate each corner triple to start at its smallest: keeps the winding
    rows = np.arange(len(g))[:, None]
    gs = g[rows, (r[:, None] + np.arange(3)) % 3]
    n = int(gs.max()) + 1 if len(gs) else 1
    _, first = np.unique((gs[:, 0] * n + gs[:, 1]) * n + gs[:, 2], return_index=True)
    first.sort()
    g, idx = g[first], idx[first]
    used, remap = np.unique(g, return_inverse=True)
    return centre[used], remap.reshape(-1, 3), idx


def _simplify(
    v: Array, f: NDArray[np.int64], max_triangles: int
) -> tuple[Array, NDArray[np.int64], NDArray[np.int64]]:
    """Vertex clustering with the smallest cell (bisected on its logarithm) that keeps at most
    ``max_triangles`` triangles; ``(v, f, face_of)`` unchanged when already within budget."""
    if len(f) <= max_triangles:
        return v, f, np.arange(len(f))
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) or 1.0
    lo, hi = math.log(diag * 1e-5), math.log(diag)
    best = cluster_vertices(v, f, diag)
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        out = cluster_vertices(v, f, math.exp(mid))
        if len(out[1]) <= max_triangles:
            best, hi = out, mid
        else:
            lo = mid
    return best


def crease_normals(
    vertices: NDArray[np.floating], faces: NDArray[np.integer], angle_deg: float = CREASE_ANGLE_DEG
) -> tuple[Array, Array, NDArray[np.int64], NDArray[np.int64]]:
    """Shading normals with sharp edges beyond ``angle_deg``.

    Every triangle corner gets the area-weighted mean normal of the triangles around its vertex
    whose normal is within ``angle_deg`` of its own triangle's; corners of one vertex with the
    same normal share a vertex. Returns ``(vertices (V', 3), normals (V', 3), faces (T, 3),
    vertex_of (V',))`` — ``vertex_of`` maps each output vertex to its input vertex.
    Degenerate (zero-area) triangles get the normal of their neighbours.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    nt = len(f)
    if nt == 0:
        return v[:0], v[:0], f.reshape(0, 3), np.zeros(0, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 · area
    area = np.linalg.norm(fn, axis=1)
    unit = fn / np.maximum(area, 1e-30)[:, None]
    corner_v = f.reshape(-1)  # (3T,)
    corner_f = np.repeat(np.arange(nt), 3)
    order = np.argsort(corner_v, kind="stable")
    sv = corner_v[order]
    starts = np.searchsorted(sv, sv, side="left")
    ends = np.searchsorted(sv, sv, side="right")
    deg = ends - starts  # faces around each corner's vertex (sorted order)
    # every (corner, face around its vertex) pair
    rep = np.repeat(np.arange(len(sv)), deg)
    offs = np.arange(len(rep)) - np.repeat(np.cumsum(deg) - deg, deg)
    other = corner_f[order][starts[rep] + offs]
    mine = corner_f[order][rep]
    cos = np.cos(math.radians(angle_deg))
    keep = np.einsum("ij,ij->i", unit[mine], unit[other]) >= cos - 1e-9
    acc = np.zeros((len(sv), 3))
    np.add.at(acc, rep[keep], fn[other[keep]])
    n_sorted = acc / np.maximum(np.linalg.norm(acc, axis=1), 1e-30)[:, None]
    normals = np.empty_like(n_sorted)
    normals[order] = n_sorted
    # share vertices between corners of one vertex with (nearly) the same normal
    q = np.round(normals * 1000.0).astype(np.int64) + 1000  # in [0, 2000]
    key = ((corner_v * 2001 + q[:, 0]) * 2001 + q[:, 1]) * 2001 + q[:, 2]
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    vertex_of = corner_v[first]
    return v[vertex_of], normals[first], inv.reshape(-1, 3), vertex_of


def merge_positions(
    vertices: NDArray[np.floating], faces: NDArray[np.integer]
) -> tuple[Array, NDArray[np.int64]]:
    """Vertices at the same place (within 10⁻⁶ of the mesh's size) made one, so the crease
    normals can see which triangles meet (files repeat a vertex per triangle or per UV seam)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if not len(v):
        return v, f
    lo = v.min(axis=0)
    step = max(float(np.linalg.norm(v.max(axis=0) - lo)), 1e-12) * 1e-6
    ijk = np.round((v - lo) / step).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    return v[first], inv.reshape(-1)[f]


def _finish(
    v: Array, f: NDArray[np.int64], face_rgba: NDArray[np.floating] | None, source: str, file_tris: int
) -> MeshData:
    """Crease normals, per-vertex colours from per-face colours, float32 / uint32 arrays."""
    vv, nn, ff, _ = crease_normals(*merge_positions(v, f))
    colors = None
    if face_rgba is not None:
        colors = np.ones((len(vv), 4), dtype=np.float32)
        colors[ff.reshape(-1)] = np.repeat(np.asarray(face_rgba, dtype=np.float32), 3, axis=0)
    return MeshData(
        vertices=vv.astype(np.float32),
        normals=nn.astype(np.float32),
        colors=colors,
        indices=ff.astype(np.uint32),
        source=source,
        file_triangles=file_tris,
    )


# ---- files -----------------------------------------------------------------------------------------
_cache: OrderedDict[tuple, MeshData] = OrderedDict()
_lock = threading.Lock()


def _read(path: Path) -> tuple[Array, NDArray[np.int64], NDArray[np.floating] | None]:
    """``(vertices, faces, face_rgba or None)`` of a mesh file, every sub-mesh of a scene placed
    by its node transform (COLLADA, OBJ groups, GLB)."""
    import trimesh  # deferred: the solver package never needs it

    try:
        loaded = trimesh.load(str(path), process=True)  # process: merge duplicate vertices
    except Exception as exc:  # trimesh raises many kinds (ValueError, KeyError, collada errors...)
        raise MeshLoadError(f"cannot read the mesh: {type(exc).__name__}: {exc}".strip(), str(path)) from None
    if isinstance(loaded, trimesh.Scene):
        parts = list(loaded.dump(concatenate=False)) if loaded.geometry else []
    else:
        parts = [loaded]
    parts = [m for m in parts if isinstance(m, trimesh.Trimesh) and len(m.faces)]
    if not parts:
        raise MeshLoadError("the file holds no triangles", str(path))
    vs, fs, cs = [], [], []
    any_colour = False
    off = 0
    for m in parts:
        vs.append(np.asarray(m.vertices, dtype=np.float64))
        fs.append(np.asarray(m.faces, dtype=np.int64) + off)
        off += len(m.vertices)
        rgba = _main_colour(m)
        any_colour |= rgba is not None
        cs.append(np.tile(rgba if rgba is not None else (1.0, 1.0, 1.0, 1.0), (len(m.faces), 1)))
    v, f = np.concatenate(vs), np.concatenate(fs)
    if not np.all(np.isfinite(v)):
        raise MeshLoadError("the mesh has non-finite vertices", str(path))
    return v, f, (np.concatenate(cs) if any_colour else None)


def _main_colour(m: object) -> tuple[float, float, float, float] | None:
    """A sub-mesh's one colour (its material's main colour, or its face colours' mean), or None
    when the file gives it no colour of its own."""
    vis = getattr(m, "visual", None)
    if vis is None:
        return None
    try:
        kind = vis.kind
        if kind == "texture" and getattr(vis, "material", None) is not None:
            c = np.asarray(vis.material.main_color, dtype=np.float64).reshape(-1)[:4]
        elif kind in ("face", "vertex"):
            c = np.asarray(vis.main_color, dtype=np.float64).reshape(-1)[:4]
        else:
            return None
    except Exception:  # a material trimesh cannot summarise: no colour of its own
        return None
    if len(c) < 3:
        return None
    c = np.concatenate([c, [255.0]])[:4] / 255.0
    return tuple(float(x) for x in np.clip(c, 0.0, 1.0))  # type: ignore[return-value]


_raw_cache: OrderedDict[tuple, tuple[Array, NDArray[np.int64], NDArray[np.floating] | None]] = OrderedDict()
_RAW_KEPT = 16


def _stat_key(p: Path) -> tuple:
    """``(resolved path, size, mtime)`` of a readable mesh file; :class:`MeshLoadError` otherwise."""
    try:
        st = p.resolve().stat()
    except OSError as exc:
        raise MeshLoadError(f"cannot open the mesh: {exc.strerror or exc}", str(p)) from None
    if not p.is_file():
        raise MeshLoadError("not a file", str(p))
    if st.st_size > MAX_MESH_BYTES:
        raise MeshLoadError(
            f"the mesh is larger than the {MAX_MESH_BYTES / 2**20:g} MiB limit ({st.st_size / 2**20:.0f} MiB)",
            str(p),
        )
    return (str(p.resolve()), st.st_size, st.st_mtime_ns)


def _raw(p: Path, key: tuple) -> tuple[Array, NDArray[np.int64], NDArray[np.floating] | None]:
    """The file's merged vertices, faces and face colours, before simplification (a few files
    kept, so :func:`load_visuals` can count triangles, then simplify, reading each file once)."""
    with _lock:
        hit = _raw_cache.get(key)
        if hit is not None:
            _raw_cache.move_to_end(key)
            return hit
    log = logging.getLogger("trimesh")  # it logs tracebacks of optional speed-ups (scipy) it lacks
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        v, f, rgba = _read(p)
    finally:
        log.setLevel(level)
    v, f = merge_positions(v, f)
    with _lock:
        _raw_cache[key] = (v, f, rgba)
        while len(_raw_cache) > _RAW_KEPT:
            _raw_cache.popitem(last=False)
    return v, f, rgba


def file_triangles(path: str | os.PathLike[str]) -> int:
    """Triangles in a mesh file (read once; :class:`MeshLoadError` when it cannot be)."""
    p = Path(path)
    return len(_raw(p, _stat_key(p))[1])


def load_mesh(path: str | os.PathLike[str], *, max_triangles: int = MESH_TRIANGLE_BUDGET) -> MeshData:
    """Read one mesh file (see the module's notes), simplified to at most ``max_triangles``.

    Cached per (resolved path, size, modification time, budget): a robot that uses one file for
    several links (the Panda's two fingers) reads it once, and reopening a scene costs nothing.
    Raises :class:`MeshLoadError` naming the file (missing, larger than :data:`MAX_MESH_BYTES`,
    not a triangle mesh, unreadable).
    """
    p = Path(path)
    file_key = _stat_key(p)
    budget = max(int(max_triangles), 12)
    key = (*file_key, budget)
    with _lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    v, f, rgba = _raw(p, file_key)
    file_tris = len(f)
    v, f, face_of = _simplify(v, f, budget)
    mesh = _finish(v, f, None if rgba is None else rgba[face_of], str(p), file_tris)
    with _lock:
        _cache[key] = mesh
        while len(_cache) > _CACHE_FILES:
            _cache.popitem(last=False)
    return mesh


_PRIMITIVES: dict[str, MeshData] = {}


def primitive_mesh(kind: str) -> MeshData:
    """A unit primitive: ``"box"`` (edges 1 m, centred), ``"cylinder"`` (radius 1, length 1 along
    z, centred; 32 sides) or ``"sphere"`` (radius 1; 320 triangles). Scale it by the shape's size."""
    hit = _PRIMITIVES.get(kind)
    if hit is not None:
        return hit
    import trimesh

    if kind == "box":
        m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    elif kind == "cylinder":
        m = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=32)
    elif kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    else:
        raise ValueError(f"unknown primitive {kind!r}; valid: box, cylinder, sphere")
    f = np.asarray(m.faces, dtype=np.int64)
    mesh = _finish(np.asarray(m.vertices, dtype=np.float64), f, None, f"<{kind}>", len(f))
    _PRIMITIVES[kind] = mesh
    return mesh


# ---- a robot's visuals ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LinkMesh:
    """One drawable of a link: ``mesh`` placed by ``T_link_mesh`` (4, 4; includes the URDF
    scale, which may be non-uniform or mirror), coloured ``rgba`` (the URDF material) or, when
    None, by the mesh's own colours or the viewer's link colour."""

    link: str
    mesh: MeshData
    T_link_mesh: Array
    rgba: tuple[float, float, float, float] | None


@dataclass(frozen=True, eq=False)
class LoadedVisuals:
    """What :func:`load_visuals` returns.

    Attributes:
        parts: every drawable, in file order.
        failed: link → why it has no mesh (missing or unreadable file): drawn as capsules.
        note: one line for the UI naming the links drawn as capsules ("" when none).
        triangles: triangles of all parts together.
    """

    parts: tuple[LinkMesh, ...]
    failed: dict[str, str]
    note: str
    triangles: int


def _placement(g: UrdfGeometry) -> Array:
    """The shape's transform in its link, with the unit primitive's or the mesh's scale."""
    if g.kind == "box":
        s = np.asarray(g.size, dtype=float)
    elif g.kind == "cylinder":
        s = np.array([g.size[0], g.size[0], g.size[1]], dtype=float)
    elif g.kind == "sphere":
        s = np.full(3, g.size[0], dtype=float)
    else:
        s = np.asarray(g.size, dtype=float)
    return np.asarray(g.T_link_geom, dtype=float) @ np.diag([*s, 1.0])


_loaded: weakref.WeakKeyDictionary[RobotVisuals, dict[int, LoadedVisuals]] = weakref.WeakKeyDictionary()


def load_visuals(visuals: RobotVisuals, *, budget: int = ROBOT_TRIANGLE_BUDGET) -> LoadedVisuals:
    """Load every mesh of ``visuals`` (each file once), within ``budget`` triangles in all.

    Never raises for a file: a missing mesh (already in ``visuals.missing``) or one that cannot
    be read puts its link in :attr:`LoadedVisuals.failed`, and the ``note`` says which links are
    drawn as capsules. Cached per ``visuals`` object and budget.
    """
    per = _loaded.setdefault(visuals, {})
    if budget in per:
        return per[budget]
    failed: dict[str, str] = {}
    short: dict[str, str] = {}  # link -> a few words for the UI line
    missing = iter(visuals.missing)
    for g in visuals.meshes:
        if not g.path:
            failed.setdefault(g.link, next(missing, f"link {g.link!r}: no mesh file"))
            short.setdefault(g.link, f"{Path(g.filename or '?').name} not found")
    files = sorted({g.path for g in visuals.meshes if g.path})
    uses = {f: sum(1 for g in visuals.meshes if g.path == f) for f in files}
    meshes: dict[str, MeshData | str] = {}
    want: dict[str, int] = {}  # each file's budget: its triangles, at most the per-file budget ...
    for f in files:
        try:
            want[f] = min(file_triangles(f), MESH_TRIANGLE_BUDGET)
        except (MeshLoadError, OSError, MemoryError) as exc:
            meshes[f] = str(exc)
    total = sum(n * uses[f] for f, n in want.items())
    if total > budget:  # ... scaled down alike when the robot's instances would exceed its budget
        want = {f: max(int(n * budget / total), 12) for f, n in want.items()}
    for f, n in want.items():  # each file read once, simplified once
        try:
            meshes[f] = load_mesh(f, max_triangles=n)
        except (MeshLoadError, OSError, MemoryError) as exc:
            meshes[f] = str(exc)
    parts: list[LinkMesh] = []
    for g in visuals.shapes:
        if g.kind == "mesh":
            got = meshes.get(g.path or "")
            if not isinstance(got, MeshData):
                if g.path:
                    failed.setdefault(g.link, f"{visuals.source}:{g.line}: link {g.link!r}: {got}")
                    short.setdefault(g.link, f"{Path(g.path).name} unreadable")
                continue
            mesh = got
        else:
            mesh = primitive_mesh(g.kind)
        parts.append(LinkMesh(g.link, mesh, _placement(g), g.rgba))
    note = ""
    if failed:
        names = sorted(failed)
        shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
        why = short[names[0]] + (", ..." if len({short[n] for n in names}) > 1 else "")
        note = f"meshes: {len(names)} link{'s' * (len(names) != 1)} drawn as capsules ({shown}): {why}"
    out = LoadedVisuals(tuple(parts), failed, note, sum(p.mesh.triangles for p in parts))
    per[budget] = out
    return out
