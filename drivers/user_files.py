"""Files the user writes (site and scene YAML): one loader and one error type.

This module sits in the ``drivers`` root because both ``orchestrator`` (site files) and
``sim_stubs`` (scene files) read YAML the user wrote, and ``sim_stubs`` may import only
``drivers``. :class:`UserError` is re-exported by ``orchestrator.errors``.

:func:`load_yaml` reads with PyYAML's safe loader and refuses, each in one line naming the
file and the line: files over :data:`MAX_BYTES`, binary and non-UTF-8 files (UTF-16 included),
nesting deeper than :data:`MAX_DEPTH`, anchors and aliases (the way a small file expands into
a huge one), and a key given twice in one mapping (PyYAML keeps the last silently).
:func:`validation_error` turns a pydantic error into a :class:`UserError` with the key path
and its line.
"""

from __future__ import annotations

import codecs
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

MAX_BYTES = 1_000_000  # a site or scene file is a few kB; this bounds memory and time
MAX_DEPTH = 32  # the deepest real key path (zenoh.auth.robots.<name>.password_file) is 5


class UserError(Exception):
    """A mistake in a file the user wrote; printed as one line, exit code 2.

    Args:
        path: the file.
        where: line ('line 12') or key ('robots.monitor.role'), or '' when the whole file.
        message: what was wrong and what was expected.
    """

    exit_code = 2

    def __init__(self, path: str, where: str, message: str) -> None:
        self.path, self.where, self.message = str(path), where, " ".join(str(message).split())
        super().__init__(str(self))

    def __str__(self) -> str:
        place = f"{self.path}:{self.where}" if self.where else self.path
        return f"{place}: {self.message}"


class _UniqueKeyLoader(yaml.SafeLoader):
    """The safe loader, refusing a mapping that repeats a key."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                if key in seen:
                    raise _Duplicate(key, seen[key], line)
                seen[key] = line
            except TypeError:  # an unhashable key: the base class reports it
                break
        return super().construct_mapping(node, deep=deep)


class _Duplicate(Exception):
    def __init__(self, key: Any, first_line: int, line: int) -> None:
        self.key, self.first_line, self.line = key, first_line, line


def load_yaml(path: str | Path, what: str) -> tuple[Any, yaml.Node | None]:
    """Read a YAML file the user wrote; return (data, node tree for line numbers).

    Args:
        path: the file.
        what: what it is, for messages, e.g. 'site file'.

    Raises:
        UserError: unreadable, too large, binary or not UTF-8, YAML syntax, too deep, an
            anchor or alias, or a repeated key; names the line where there is one.
    """
    p = str(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise UserError(p, "", f"cannot read {what}: {exc.strerror}") from None
    if len(raw) > MAX_BYTES:
        raise UserError(
            p, "", f"{what} is larger than {MAX_BYTES // 1000} kB; expected a small YAML text file"
        )
    text = _decode(raw, p, what)
    try:
        _check_events(text, p)
        loader = _UniqueKeyLoader(text)
        try:
            node = loader.get_single_node()
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except _Duplicate as dup:
        raise UserError(
            p,
            f"line {dup.line}",
            f"key '{dup.key}' appears twice in one mapping (first on line {dup.first_line})",
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}" if mark else ""
        raise UserError(p, where, f"YAML syntax error: {getattr(exc, 'problem', None) or exc}") from None
    return data, node


def _decode(raw: bytes, path: str, what: str) -> str:
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE, codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)):
        raise UserError(path, "", f"{what} is UTF-16 or UTF-32 encoded; save it as UTF-8")
    nul = raw.find(b"\0")
    if nul >= 0:
        line = raw.count(b"\n", 0, nul) + 1
        raise UserError(path, f"line {line}", f"{what} is binary (a NUL byte); expected UTF-8 YAML text")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise UserError(
            path, f"line {line}", f"{what} is not UTF-8 text (byte 0x{raw[exc.start]:02x})"
        ) from None


def _check_events(text: str, path: str) -> None:
    """Refuse deep nesting and aliases before composing (PyYAML composes recursively)."""
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        line = event.start_mark.line + 1
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise UserError(path, f"line {line}", f"nested deeper than {MAX_DEPTH} levels")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
            raise UserError(path, f"line {line}", "anchors and aliases (&name, *name) are not supported here")


def line_of(node: yaml.Node | None, loc: list | tuple) -> int | None:
    """1-based line of the deepest node along the key path ``loc`` that exists in the YAML."""
    line = None
    for key in loc:
        if isinstance(node, yaml.SequenceNode) and isinstance(key, int) and 0 <= key < len(node.value):
            node = node.value[key]
            line = node.start_mark.line + 1
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if k.value == str(key):
                    line, node = k.start_mark.line + 1, v
                    break
            else:
                break
        else:
            break
    return line


def validation_error(
    path: str | Path,
    node: yaml.Node | None,
    exc: ValidationError,
    key_name: Callable[[list], str] | None = None,
) -> UserError:
    """The first error of ``exc`` as a :class:`UserError` naming the key path and its line.

    Args:
        key_name: how to spell a key path (default: dotted, e.g. 'robots.monitor.role').
    """
    err = exc.errors()[0]
    loc = list(err["loc"])
    line = line_of(node, loc)
    key = key_name(loc) if key_name else ".".join(str(p) for p in loc)
    msg = err["msg"].removeprefix("Value error, ")
    return UserError(str(path), f"line {line}" if line else "", f"{key}: {msg}" if key else msg)
