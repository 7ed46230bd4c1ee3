"""The safe XML parse shared by the URDF and SRDF readers, with every element's source line.

:func:`_parse_xml` parses with :mod:`defusedxml` (entity declarations, entity bombs, external
entities and DTDs refused; errors located as ``file:line``) and records each element's line
(:func:`_line`); :func:`_blank_late_declaration` accepts whitespace or a byte-order mark before
the ``<?xml ...?>`` declaration without moving any line. The attribute readers :func:`_floats`,
:func:`_float` and :func:`_origin` (``<origin xyz rpy>`` → a (4, 4) transform, metres and
radians) record a located problem and return None for a bad value; :class:`_Ignored` collects
ignored elements for one warning per element name.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any
from xml.etree.ElementTree import Element, ParseError, TreeBuilder

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser
from numpy.typing import NDArray

from ..errors import FileFormatError
from ..spatial import make_transform
from ._problems import Problems

Array = NDArray[np.float64]


_LINE = "\x00line"  # attribute key holding an element's line (cannot occur in real XML)


_LATE_DECLARATION = re.compile(r"[ \t\r\n\ufeff]+(<\?xml\b.*?\?>)", re.S)


class _LineTreeBuilder(TreeBuilder):
    """A TreeBuilder that records each element's source line in a private attribute."""

    def __init__(self) -> None:
        super().__init__()
        self.expat: Any = None

    def start(self, tag: str, attrs: dict[str, str]) -> Element:  # type: ignore[override]
        line = self.expat.CurrentLineNumber if self.expat is not None else 0
        return super().start(tag, {**attrs, _LINE: str(line)})


def _line(e: Element) -> str:
    return e.get(_LINE, "0")


class _ExternalDTDError(Exception):
    pass


def _blank_late_declaration(text: str) -> str:
    """``text`` with an XML declaration that whitespace or a byte-order mark precedes blanked out.

    XML allows nothing before ``<?xml ...?>``, but real files start with a newline (PyBullet's
    ``diff_ring.urdf``) or a BOM after an editor's blank line; expat refuses them ("XML or text
    declaration not at start of entity"). The text is already decoded, so the declaration says
    nothing we need: it is replaced by spaces (its own newlines kept) and a BOM by a space, so
    every line and column the parser reports is still the file's.
    """
    text = text.removeprefix("\ufeff")  # a str given directly may still hold the BOM
    m = _LATE_DECLARATION.match(text)
    if m is None:
        return text
    lead = m.group(0)[: m.start(1)].replace("\ufeff", " ")
    decl = re.sub(r"[^\n]", " ", m.group(1))
    return lead + decl + text[m.end() :]


def _parse_xml(text: str, name: str) -> Element:
    target = _LineTreeBuilder()
    parser = DefusedXMLParser(target=target, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    target.expat = parser.parser

    def doctype(_name: str, sysid: str | None, pubid: str | None, _internal: bool) -> None:
        if sysid or pubid:
            raise _ExternalDTDError(sysid or pubid or "")

    parser.parser.StartDoctypeDeclHandler = doctype
    try:
        parser.feed(text)
        return parser.close()
    except ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else 0
        msg = str(exc).split(": line")[0]
        raise FileFormatError(f"malformed XML: {msg}", f"{name}:{line}") from None
    except _ExternalDTDError as exc:
        line = getattr(parser.parser, "CurrentLineNumber", 0)
        raise FileFormatError(
            f"unsafe XML refused: external DTD {exc.args[0]!r} (nothing is fetched)", f"{name}:{line}"
        ) from None
    except DefusedXmlException as exc:
        line = getattr(parser.parser, "CurrentLineNumber", 0)
        kind = type(exc).__name__
        why = {
            "EntitiesForbidden": "entity declarations are not allowed (entity bombs, external entities)",
            "ExternalReferenceForbidden": "external entities / references are not allowed",
            "DTDForbidden": "a DTD (<!DOCTYPE ...>) is not allowed in a URDF",
        }.get(kind, str(exc))
        raise FileFormatError(f"unsafe XML refused: {why}", f"{name}:{line}") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise FileFormatError(f"cannot parse XML: {exc}", name) from None


def _floats(p: Problems, e: Element, attr: str, n: int, default: tuple[float, ...] | None) -> Array | None:
    raw = e.get(attr)
    where = _line(e)
    if raw is None:
        if default is None:
            p.add(where, f"<{e.tag}> needs attribute {attr!r}")
            return None
        return np.array(default, dtype=float)
    parts = raw.split()
    if len(parts) != n:
        p.add(where, f"<{e.tag} {attr}={raw!r}>: expected {n} numbers, got {len(parts)}")
        return None
    try:
        vals = np.array([float(s) for s in parts])
    except ValueError:
        p.add(where, f"<{e.tag} {attr}={raw!r}>: not a list of numbers")
        return None
    if not np.all(np.isfinite(vals)):
        p.add(where, f"<{e.tag} {attr}={raw!r}>: numbers must be finite (no nan / inf)")
        return None
    return vals


def _float(p: Problems, e: Element, attr: str, default: float | None) -> float | None:
    v = _floats(p, e, attr, 1, None if default is None else (default,))
    return None if v is None else float(v[0])


def _origin(p: Problems, parent: Element) -> Array | None:
    o = parent.find("origin")
    if o is None:
        return np.eye(4)
    xyz = _floats(p, o, "xyz", 3, (0.0, 0.0, 0.0))
    rpy = _floats(p, o, "rpy", 3, (0.0, 0.0, 0.0))
    if xyz is None or rpy is None:
        return None
    return make_transform(xyz, rpy)


class _Ignored:
    """Collects ignored elements by name (one warning per name, listing lines)."""

    def __init__(self) -> None:
        self.lines: dict[str, list[str]] = {}

    def add(self, what: str, line: str) -> None:
        self.lines.setdefault(what, []).append(line)

    def warnings(self, name: str, why: Mapping[str, str]) -> list[str]:
        out = []
        for what, lines in self.lines.items():
            shown = ", ".join(lines[:8]) + (f", ... ({len(lines)} in all)" if len(lines) > 8 else "")
            out.append(
                f"{name}:{lines[0]}: {what} ignored ({why.get(what, 'not used by ikplay')}); lines {shown}"
            )
        return out


def _tag(e: Element) -> str:
    return e.tag if isinstance(e.tag, str) else "?"
