"""DH files: a Denavit–Hartenberg table (standard or modified) in JSON or as a text table.

Both forms build the same :func:`ikcore.dh.model_from_dh` model (see :mod:`ikcore.dh` for the two
conventions). Lengths in metres; angles in radians unless ``angles`` says ``deg`` (then
``alpha``, ``theta`` and a revolute joint's limits are in degrees).

JSON (``*.json``; UTF-8, at most 20 MB)::

    {"format": "dh", "version": 1,
     "name": "panda", "description": "Franka Emika Panda (Franka's modified DH table)",
     "convention": "modified",                  # or "standard"
     "angles": "rad",                           # optional, "rad" (default) or "deg"
     "rows": [{"a": 0.0, "alpha": 0.0, "d": 0.333, "theta": 0.0, "kind": "revolute",
               "lower": -2.8973, "upper": 2.8973, "name": "panda_link1"}, ...],
     "base": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},   # optional, frame 0 in the world (or 4x4)
     "tool": {"xyz": [0, 0, 0.107]},                 # optional, the site in the last frame
     "site": "flange"}                               # optional, default "tool"

Per row: ``a``, ``alpha``, ``d`` required; ``theta`` (default 0) is the constant offset;
``kind`` revolute (default) or prismatic; ``lower`` / ``upper`` optional (null = unlimited);
``name`` optional (the body name; default ``link<i>``).

Text (any other extension, e.g. ``*.dh``): ``key: value`` lines for name, description,
convention, angles, site, base and tool (``x y z [roll pitch yaw]``), then one row per joint —
``a alpha d theta [kind [lower upper [name]]]`` separated by spaces, ``-`` for an unlimited limit.
``#`` starts a comment::

    # UR5, standard DH
    name: ur5
    convention: standard
    #   a        alpha    d        theta  kind      lower     upper    name
        0        1.5708   0.089159 0      revolute  -6.2832   6.2832   ur5_link1

Errors are :class:`~ikcore.io.FileProblemsError` listing every problem, located by JSON
path (``panda.dh.json: $.rows[3].alpha``) or line (``ur5.dh:7``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..dh import DHRow, model_from_dh
from ..errors import IkError
from ..model import MAX_BODIES, MAX_LENGTH, Model
from ..spatial import make_transform
from ._problems import Problems, tree_problem
from ._reading import MAX_FILE_BYTES, parse_json, read_text

__all__ = ["dh_from_dict", "dh_from_text", "dh_to_dict", "load_dh"]

_KEYS = ("format", "version", "name", "description", "convention", "angles", "rows", "base", "tool", "site")
_ROW_KEYS = ("a", "alpha", "d", "theta", "kind", "lower", "upper", "name")


def load_dh(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> Model:
    """Read a DH file: JSON when the name ends in ``.json`` or the content starts with ``{``
    (as :func:`ikcore.io.opening.file_kind` decides), else the text table form."""
    p = Path(path)
    text = read_text(p, max_bytes=max_bytes, what="DH file")
    if p.suffix.lower() == ".json" or (p.suffix.lower() != ".dh" and text.lstrip().startswith("{")):
        return dh_from_dict(parse_json(text, str(p)), location=str(p))
    return dh_from_text(text, location=str(p))


def _finish(
    p: Problems,
    name: str,
    rows: list[DHRow],
    convention: str,
    base: np.ndarray | None,
    tool: np.ndarray | None,
    site: str,
    where: str,
) -> Model:
    p.raise_if_any()
    try:
        return model_from_dh(name, rows, convention=convention, tool=tool, base=base, site=site)
    except IkError as exc:
        p.add(where, str(exc))
        p.raise_if_any()
        raise  # pragma: no cover


def dh_from_dict(data: Any, *, location: str = "", path: str = "$") -> Model:
    """Build a model from the JSON form of a DH table (see the module docstring).

    ``location`` names the file and ``path`` the table's place in it (for inline tables).
    """
    p = Problems(location)
    bad = tree_problem(data, path)
    if bad is not None:
        p.add(*bad)
        p.raise_if_any()
    d = p.mapping(data, path)
    if d is None:
        p.raise_if_any()
    assert d is not None
    p.keys(d, path, required=("rows",), optional=tuple(k for k in _KEYS if k != "rows"))
    if "format" in d and d["format"] != "dh":
        p.add(f"{path}.format", f'must be "dh", got {d["format"]!r}')
    if "version" in d and d["version"] != 1:
        p.add(f"{path}.version", f"unknown DH file version {d['version']!r}; this build reads version 1")
    name = p.string(d.get("name", "dh_robot"), f"{path}.name") or "dh_robot"
    p.string(d.get("description", ""), f"{path}.description", nonempty=False)
    convention = p.string(d.get("convention", "standard"), f"{path}.convention") or "standard"
    if convention not in ("standard", "modified"):
        p.add(f"{path}.convention", f"unknown convention {convention!r}; valid: standard, modified")
    angles = d.get("angles", "rad")
    if angles not in ("rad", "deg"):
        p.add(f"{path}.angles", f'must be "rad" or "deg", got {angles!r}')
    scale = math.pi / 180.0 if angles == "deg" else 1.0
    base = p.transform(d["base"], f"{path}.base") if "base" in d else None
    tool = p.transform(d["tool"], f"{path}.tool") if "tool" in d else None
    site = p.string(d.get("site", "tool"), f"{path}.site") or "tool"
    rows_raw = p.array(d.get("rows"), f"{path}.rows", max_len=MAX_BODIES)
    rows: list[DHRow] = []
    if rows_raw is not None and not rows_raw:
        p.add(f"{path}.rows", "a DH table needs at least one row")
    for i, r in enumerate(rows_raw or []):
        rw = f"{path}.rows[{i}]"
        row = p.mapping(r, rw)
        if row is None:
            continue
        p.keys(row, rw, required=("a", "alpha", "d"), optional=("theta", "kind", "lower", "upper", "name"))
        vals = {k: p.number(row[k], f"{rw}.{k}", bound=MAX_LENGTH) for k in ("a", "alpha", "d") if k in row}
        theta = p.number(row.get("theta", 0.0), f"{rw}.theta", bound=MAX_LENGTH)
        kind = p.string(row.get("kind", "revolute"), f"{rw}.kind")
        if kind is not None and kind not in ("revolute", "prismatic"):
            p.add(f"{rw}.kind", f"DH joints are 'revolute' or 'prismatic', got {kind!r}")
            kind = None
        lims = []
        for k in ("lower", "upper"):
            v = row.get(k)
            lims.append(None if v is None else p.number(v, f"{rw}.{k}", bound=MAX_LENGTH))
        bname = p.string(row["name"], f"{rw}.name") if "name" in row else None
        if len(vals) < 3 or any(v is None for v in vals.values()) or theta is None or kind is None:
            continue
        if any(row.get(k) is not None and v is None for k, v in zip(("lower", "upper"), lims, strict=True)):
            continue
        lim_scale = scale if kind == "revolute" else 1.0
        lo, hi = (None if v is None else v * lim_scale for v in lims)
        if lo is not None and hi is not None and lo > hi:
            p.add(rw, f"lower limit {lims[0]} exceeds upper limit {lims[1]}")
            continue
        rows.append(
            DHRow(
                a=vals["a"],
                alpha=vals["alpha"] * scale,
                d=vals["d"],
                theta=theta * scale,  # type: ignore[operator]
                kind=kind,
                lower=lo,
                upper=hi,
                name=bname,
            )
        )
    return _finish(p, name, rows, convention, base, tool, site, path)


def _tokens_transform(p: Problems, value: str, where: str, scale: float) -> np.ndarray | None:
    parts = value.split()
    try:
        nums = [float(s) for s in parts]
    except ValueError:
        p.add(where, f"expected 3 or 6 numbers (x y z [roll pitch yaw]), got {value!r}")
        return None
    if len(nums) not in (3, 6) or not all(math.isfinite(v) and abs(v) <= MAX_LENGTH for v in nums):
        p.add(
            where,
            f"expected 3 or 6 finite numbers within ±{MAX_LENGTH:g} (x y z [roll pitch yaw]), got {value!r}",
        )
        return None
    return make_transform(nums[:3], None if len(nums) == 3 else np.array(nums[3:]) * scale)


def dh_from_text(text: str, *, location: str = "") -> Model:
    """Build a model from the text-table form of a DH file (see the module docstring)."""
    p = Problems(location)
    meta: dict[str, tuple[str, str]] = {}
    rows_raw: list[tuple[str, list[str]]] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        head = line.split(None, 1)[0]
        if head.endswith(":") or (":" in head and not _is_number(head.split(":")[0])):
            key, _, value = line.partition(":")
            key = key.strip().lower()
            if key not in ("name", "description", "convention", "angles", "site", "base", "tool"):
                p.add(
                    str(n),
                    f"unknown key {key!r}; valid keys: name, description, convention, angles, "
                    "site, base, tool",
                )
                continue
            meta[key] = (value.strip(), str(n))
            continue
        if len(rows_raw) >= MAX_BODIES:
            p.add(str(n), f"more than {MAX_BODIES} rows")
            break
        rows_raw.append((str(n), line.split()))
    angles, aline = meta.get("angles", ("rad", "0"))
    if angles not in ("rad", "deg"):
        p.add(aline, f"angles must be rad or deg, got {angles!r}")
    scale = math.pi / 180.0 if angles == "deg" else 1.0
    convention, cline = meta.get("convention", ("standard", "0"))
    if convention not in ("standard", "modified"):
        p.add(cline, f"unknown convention {convention!r}; valid: standard, modified")
    base = _tokens_transform(p, meta["base"][0], meta["base"][1], scale) if "base" in meta else None
    tool = _tokens_transform(p, meta["tool"][0], meta["tool"][1], scale) if "tool" in meta else None
    if not rows_raw:
        p.add("1", "no table rows found (a alpha d theta [kind [lower upper [name]]])")
    rows: list[DHRow] = []
    for ln, toks in rows_raw:
        if len(toks) not in (4, 5, 7, 8):
            p.add(
                ln,
                f"a row has 4, 5, 7 or 8 columns (a alpha d theta [kind [lower upper [name]]]), "
                f"got {len(toks)}",
            )
            continue
        nums: list[float] = []
        for col, t in zip(("a", "alpha", "d", "theta"), toks[:4], strict=True):
            v = _num(t)
            if v is None:
                p.add(ln, f"column {col}: {t!r} is not a finite number within ±{MAX_LENGTH:g}")
            else:
                nums.append(v)
        kind = toks[4] if len(toks) >= 5 else "revolute"
        if kind not in ("revolute", "prismatic"):
            p.add(ln, f"kind must be revolute or prismatic, got {kind!r}")
            continue
        lims: list[float | None] = [None, None]
        if len(toks) >= 7:
            for i, t in enumerate(toks[5:7]):
                if t != "-":
                    v = _num(t)
                    if v is None:
                        p.add(
                            ln,
                            f"limit {t!r} is not a finite number within ±{MAX_LENGTH:g} (use - for unlimited)",
                        )
                        nums = []
                    else:
                        lims[i] = v * (scale if kind == "revolute" else 1.0)
        if len(nums) != 4:
            continue
        if lims[0] is not None and lims[1] is not None and lims[0] > lims[1]:
            p.add(ln, f"lower limit {toks[5]} exceeds upper limit {toks[6]}")
            continue
        rows.append(
            DHRow(
                a=nums[0],
                alpha=nums[1] * scale,
                d=nums[2],
                theta=nums[3] * scale,
                kind=kind,
                lower=lims[0],
                upper=lims[1],
                name=toks[7] if len(toks) == 8 else None,
            )
        )
    name = meta.get("name", ("dh_robot", ""))[0] or "dh_robot"
    site = meta.get("site", ("tool", ""))[0] or "tool"
    return _finish(p, name, rows, convention, base, tool, site, "1")


def _is_number(s: str) -> bool:
    return _num(s) is not None


def _num(s: str) -> float | None:
    """A table entry as a finite number within ±MAX_LENGTH (m or rad), else None."""
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) and abs(v) <= MAX_LENGTH else None


def dh_to_dict(
    name: str,
    rows: list[DHRow],
    *,
    convention: str,
    tool: np.ndarray | None = None,
    base: np.ndarray | None = None,
    site: str = "tool",
    description: str = "",
) -> dict[str, Any]:
    """The JSON form of a DH table (for writing DH files)."""
    out: dict[str, Any] = {"format": "dh", "version": 1, "name": name}
    if description:
        out["description"] = description
    out["convention"] = convention
    out["rows"] = [
        {
            k: v
            for k, v in (
                ("a", r.a),
                ("alpha", r.alpha),
                ("d", r.d),
                ("theta", r.theta),
                ("kind", r.kind),
                ("lower", r.lower),
                ("upper", r.upper),
                ("name", r.name),
            )
            if v is not None
        }
        for r in rows
    ]
    for key, T in (("base", base), ("tool", tool)):
        if T is not None:
            T = np.asarray(T, dtype=float)
            out[key] = {"xyz": T[:3, 3].tolist()} if np.array_equal(T[:3, :3], np.eye(3)) else T.tolist()
    out["site"] = site
    return out
