"""Griffe extension: render demoreel's docstrings as they are written.

demoreel's docstrings use numpy-style sections with the short form ``name : what it is`` (a
description, often with its shape and unit, in the place numpy style keeps for a type), and
Sphinx roles (:func:`x`, :class:`~x`) in prose. Parsed as plain numpy style, those
descriptions would land in the Type column. This extension parses each docstring once, moves
such a "type" that is really prose into the description (taking the type from the
signature or the attribute's annotation instead), and turns the roles into code spans.
Nothing is imported; only the parsed sections that mkdocstrings renders change, and they are
parsed when rendered, with the handler's own parser and warnings.
"""

from __future__ import annotations

import ast
import re
from functools import cached_property
from typing import Any

from griffe import (
    Alias,
    Docstring,
    DocstringSection,
    DocstringSectionAttributes,
    DocstringSectionOtherParameters,
    DocstringSectionParameters,
    DocstringSectionReturns,
    DocstringSectionText,
    Extension,
    Object,
)

_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|obj|exc):`(~?)([^`]+)`")
_TYPE_NODES = (ast.Expression, ast.Name, ast.Attribute, ast.Subscript, ast.Tuple, ast.BinOp, ast.BitOr)
_TYPE_NODES += (ast.Constant, ast.Load, ast.List, ast.Slice)


def _roles(text: str) -> str:
    def code(m: re.Match) -> str:
        target = m.group(2)
        return f"`{target.rsplit('.', 1)[-1] if m.group(1) else target}`"

    return _ROLE.sub(code, text)


def _is_prose(annotation: Any) -> bool:
    """A docstring "type" that is really a description: not a plain type expression."""
    text = str(annotation).strip() if annotation is not None else ""
    if not text:
        return False
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        return True
    return not all(isinstance(node, _TYPE_NODES) for node in ast.walk(tree))


def _fix(obj: Object, sections: list[DocstringSection]) -> None:
    params = {p.name: p for p in getattr(obj, "parameters", [])}
    for section in sections:
        if isinstance(section, DocstringSectionText):
            section.value = _roles(section.value)
            continue
        if not isinstance(
            section,
            DocstringSectionParameters
            | DocstringSectionOtherParameters
            | DocstringSectionAttributes
            | DocstringSectionReturns,
        ):
            continue
        for item in section.value:
            item.description = _roles(item.description or "")
            if not _is_prose(item.annotation):
                continue
            # the "type" is the description's first line
            item.description = _roles(str(item.annotation)) + ("\n" + item.description if item.description else "")
            if isinstance(section, DocstringSectionReturns):
                single = len(section.value) == 1
                item.annotation = getattr(obj, "returns", None) if single else None
            elif isinstance(section, DocstringSectionAttributes):
                member = obj.members.get(item.name)
                item.annotation = None if member is None or member.is_alias else member.annotation
            else:
                param = params.get(item.name)
                item.annotation = None if param is None else param.annotation


class _RenderedDocstring(Docstring):
    """A docstring whose sections are fixed when they are first parsed, that is, only when
    mkdocstrings renders its object (so griffe warns about the rendered docstrings only)."""

    @cached_property
    def parsed(self) -> list[DocstringSection]:
        sections = self.parse()
        _fix(self.parent, sections)
        return sections


def _walk(obj: Object) -> None:
    if obj.docstring is not None:
        obj.docstring.__class__ = _RenderedDocstring
    for member in obj.members.values():
        if not isinstance(member, Alias):
            _walk(member)


class DemoreelDocstrings(Extension):
    def on_package(self, *, pkg: Object, **kwargs: Any) -> None:
        _walk(pkg)
