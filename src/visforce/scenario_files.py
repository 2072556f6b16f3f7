"""Scenario sources: built-in names and paths, file encodings, TOML parsing with nesting limits.

- a bare word of ``[A-Za-z0-9_-]`` always names a built-in scenario, even when a file or folder
  of that name exists in the working directory; anything else (a separator, a suffix such as
  ``.toml`` or ``.npz``, ``.``, ``..``) is a path;
- a scenario file must be a regular file of UTF-8 text (a leading BOM is accepted, NUL bytes are
  not), at most :data:`MAX_FILE_BYTES`; a directory is named as one (with a hint at its
  ``scenario.toml`` when it holds one);
- arrays nest at most :data:`~visforce.scenario_input.MAX_DEPTH` levels, tables at most
  :data:`MAX_TABLE_DEPTH`.

Every problem is a :class:`~visforce.scenario_input.ScenarioError` on key ``"scenario"`` (or the
key whose value nests too deeply).
"""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from visforce.scenario_input import (
    MAX_DEPTH,
    ScenarioError,
    check_depth,
    check_text,
    show,
    show_path,
)

#: Deepest nesting of tables a scenario file may have (``[section]`` then ``key`` is 1).
MAX_TABLE_DEPTH = 8
#: Largest scenario file read, bytes.
MAX_FILE_BYTES = 4 * 2**20


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with visforce."""
    folder = resources.files("visforce") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


_BARE_WORD = re.compile(r"[A-Za-z0-9_-]+")


def is_path_text(source: str) -> bool:
    """Whether a source string means a path rather than a built-in name.

    A built-in name is a bare word of ``[A-Za-z0-9_-]`` (``planar``, ``curve-robust``); anything
    else (a path separator, a ``.toml`` or any other suffix such as ``log.npz``, ``.``, ``..``)
    is a path.
    """
    return not _BARE_WORD.fullmatch(source)


def decode_text(data: bytes, origin: str) -> str:
    """Scenario file bytes -> text: UTF-8 (a leading BOM dropped), no NUL bytes.

    Raises
    ------
    ScenarioError
        On key ``"scenario"``, saying the file is not UTF-8 text.
    """
    hint = ""
    if data[:4] == b"PK\x03\x04":
        hint = " (it is a zip archive, e.g. a log.npz)"
    elif data[:6] == b"\x93NUMPY":
        hint = " (it is a .npy array)"
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            "scenario",
            f"{origin} is not UTF-8 text (byte {exc.start} is {data[exc.start]:#04x}){hint}; "
            "a scenario is a TOML text file",
        ) from None
    if "\x00" in text:
        raise ScenarioError(
            "scenario",
            f"{origin} is not UTF-8 text (it holds NUL bytes: a binary file?){hint}; "
            "a scenario is a TOML text file",
        )
    return text


def _read_path(path: Path) -> str:
    shown = show_path(path)
    try:
        if not path.exists():
            raise ScenarioError("scenario", f"no such file: {shown}")
        if path.is_dir():
            inner = path / "scenario.toml"
            hint = f"; did you mean {show_path(inner)}?" if inner.is_file() else ""
            raise ScenarioError(
                "scenario", f"{shown} is a directory, not a scenario .toml file{hint}"
            )
        if not path.is_file():
            raise ScenarioError("scenario", f"{shown} is not a regular file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(
                "scenario",
                f"{shown} is {size:,} bytes; a scenario file is at most {MAX_FILE_BYTES:,} bytes",
            )
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError("scenario", f"cannot read {shown}: {exc.strerror or exc}") from None
    except ValueError as exc:  # embedded NUL and the like
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError("scenario", f"not a usable path: {shown}") from None
    return decode_text(data, shown)


def read_source(source: Any) -> str:
    """The TOML text of a scenario source.

    Parameters
    ----------
    source : str or os.PathLike
        A built-in name (a bare word, see :func:`is_path_text`) or a path to a ``.toml`` file.

    Raises
    ------
    ScenarioError
        On key ``"scenario"``: an unknown built-in, a missing file, a directory, a file that is
        not UTF-8 text, too large or unreadable.
    """
    if isinstance(source, os.PathLike):
        try:
            path = Path(source)
        except TypeError:
            raise ScenarioError("scenario", f"not a usable path: {show(source)}") from None
        check_text("scenario", str(path), "the path")
        return _read_path(path)
    if not isinstance(source, str):
        raise ScenarioError(
            "scenario",
            f"must be a built-in name or a path to a .toml file, got {type(source).__name__}",
        )
    check_text("scenario", source, "the scenario name or path")
    if is_path_text(source):
        return _read_path(Path(source))
    names = builtin_scenarios()
    if source not in names:
        hint = ""
        try:
            if source and Path(source).exists():
                hint = f" (to load the file or folder {show_path(source)} here, write ./{source})"
        except (OSError, ValueError):
            pass
        raise ScenarioError(
            "scenario",
            f"unknown scenario {show(source)}; built in: {', '.join(names)}{hint}",
        )
    return (resources.files("visforce") / "scenarios" / f"{source}.toml").read_text("utf-8")


def parse_toml(text: str) -> dict[str, Any]:
    """Scenario text -> nested tables.

    Raises
    ------
    ScenarioError
        On key ``"scenario"`` for invalid TOML, tables nested deeper than
        :data:`MAX_TABLE_DEPTH`, or the key whose arrays nest deeper than :data:`MAX_DEPTH`.
    """
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("scenario", f"not valid TOML: {_clip(str(exc), 200)}") from None
    except RecursionError:
        raise ScenarioError(
            "scenario", f"arrays or tables nested too deeply (arrays: at most {MAX_DEPTH} levels)"
        ) from None
    except ValueError as exc:  # an integer literal beyond Python's int-to-text limit
        raise ScenarioError("scenario", f"not valid TOML: {_clip(str(exc), 200)}") from None
    # walk the tables without recursion: deep tables and deep arrays are named by their key
    stack: list[tuple[str, Any, int]] = [("", tree, 0)]
    while stack:
        prefix, node, d = stack.pop()
        if d > MAX_TABLE_DEPTH:
            raise ScenarioError(
                prefix.rstrip("."), f"tables nested more than {MAX_TABLE_DEPTH} deep"
            )
        for k, v in node.items():
            if isinstance(v, Mapping):
                stack.append((f"{prefix}{k}.", v, d + 1))
            else:
                check_depth(f"{prefix}{k}", v)
    return tree
