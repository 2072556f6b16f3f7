"""The scenario's front door: overrides and names read safely, before validation.

Everything that turns outside input into plain values lives here (the sources, built-in names
and files, are :mod:`visforce.scenario_files`): the text of ``--set dotted.key=value``
overrides, the library's override arguments (strings, pairs, dicts, numpy values) and the
scenario name that output folders are made from. Every problem is a :class:`ScenarioError`
naming the key (``"scenario"`` for the source, ``"overrides"`` for a malformed override
argument) with a message that never echoes more than :data:`MAX_SHOWN` characters of the bad
value.

Rules (README "Reliability"):

- override text must be one line of printable text (no newline, NUL or other control character);
- arrays nest at most :data:`MAX_DEPTH` levels (a matrix gain is 2);
- a scenario ``name`` is 1..64 characters of ``[A-Za-z0-9._-]`` not starting with ``.`` or ``-``
  (:func:`safe_name` maps anything to such a name).
"""

from __future__ import annotations

import re
import reprlib
import tomllib
import unicodedata
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Characters of a bad value that a message shows at most (then "...").
MAX_SHOWN = 80
#: Deepest nesting of arrays a value may have (a matrix is 2).
MAX_DEPTH = 3
#: A valid scenario name (also a safe single folder name).
NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,63}")
NAME_RULE = "1 to 64 characters of A-Z a-z 0-9 . _ -, not starting with '.' or '-'"


class ScenarioError(ValueError):
    """A scenario value is missing, unknown or not allowed.

    Attributes
    ----------
    key : str
        The dotted key at fault (``"scenario"`` for the source, ``"overrides"`` for a malformed
        override argument). The message shows it escaped and truncated to ~80 characters.
    message : str
        What is wrong, without the key (``str(error)`` is ``scenario key 'KEY': MESSAGE``).
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"scenario key '{show_key(key)}': {message}")
        self.key = key
        self.message = message


# --------------------------------------------------------------------------- showing values
_repr = reprlib.Repr()
_repr.maxlevel = MAX_DEPTH + 1
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 8
_repr.maxstring = _repr.maxother = MAX_SHOWN
_repr.maxlong = 40


def _clip(text: str, limit: int = MAX_SHOWN) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def show(value: Any, limit: int = MAX_SHOWN) -> str:
    """A short printable rendering of any value (repr, at most ``limit`` characters).

    Never raises: huge integers (beyond Python's int-to-text limit), deep or self-referencing
    lists and objects whose ``repr`` fails are all shown in a few words.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"<an integer of about {int(value.bit_length() * 0.30103) + 1} digits>"
    try:
        text = _repr.repr(value)
    except Exception:  # noqa: BLE001 (a repr that fails is shown by its type)
        text = f"<{type(value).__name__}>"
    text = re.sub(r"\s*[\r\n]\s*", " ", text)  # one line (numpy reprs span several)
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return _clip(text, limit)


def show_key(key: Any) -> str:
    """A key as a message shows it: as is when short and printable, else escaped and clipped."""
    if isinstance(key, str) and key.isprintable() and len(key) <= MAX_SHOWN:
        return key
    if isinstance(key, str):
        return _clip(repr(key)[1:-1])
    return show(key)


def show_path(path: Any) -> str:
    """A file path as a message shows it: whole when printable (a user needs all of it to find
    the file; bounded at 1024 characters), else escaped and clipped like a bad value."""
    text = str(path)
    if text.isprintable() and len(text) <= 1024:
        return text
    return _clip(repr(text)[1:-1])


def control_character(text: str) -> tuple[int, str] | None:
    """The first control character of ``text`` (C0/C1 controls, DEL, line/paragraph separators).

    Returns
    -------
    (index, character) or None
    """
    for i, ch in enumerate(text):
        if ch.isprintable() or ch == " ":
            continue
        if unicodedata.category(ch) in ("Cc", "Zl", "Zp"):
            return i, ch
    return None


def check_text(key: str, text: str, what: str = "the value") -> None:
    """Refuse text holding a control character (a newline would silently cut it, a NUL break
    paths).

    Raises
    ------
    ScenarioError
        Naming ``key``, the character and its position.
    """
    found = control_character(text)
    if found is not None:
        i, ch = found
        raise ScenarioError(
            key,
            f"{what} contains a control character ({ch!r} at position {i}); "
            "it must be one line of printable text",
        )


# --------------------------------------------------------------------------- nesting, numpy
def nesting_depth(value: Any, stop: int = MAX_DEPTH + 1) -> int:
    """How many levels of lists/tuples (and arrays) ``value`` nests, counted without recursion.

    Counting stops at ``stop`` (a self-referencing list is not followed for ever).
    """
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, d = stack.pop()
        if isinstance(item, np.ndarray):
            deepest = max(deepest, d + item.ndim)
            continue
        if isinstance(item, list | tuple):
            d += 1
            deepest = max(deepest, d)
            if deepest >= stop:
                return deepest
            stack.extend((x, d) for x in item)
        elif isinstance(item, Mapping):
            stack.extend((x, d) for x in item.values())
    return deepest


def check_depth(key: str, value: Any) -> None:
    """Refuse arrays nested more than :data:`MAX_DEPTH` levels."""
    depth = nesting_depth(value)
    if depth > MAX_DEPTH:
        raise ScenarioError(
            key,
            f"arrays nested more than {MAX_DEPTH} levels deep are not allowed (a matrix gain is "
            f"2 levels), got {show(value)}",
        )


def to_plain(key: str, value: Any) -> Any:
    """Numpy scalars and arrays -> plain Python floats, ints, bools and (nested) lists.

    Tuples become lists. Anything else is returned as it is (validation judges it).

    Raises
    ------
    ScenarioError
        When the value nests deeper than :data:`MAX_DEPTH`.
    """
    check_depth(key, value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [to_plain(key, x) for x in value]
    return value


# --------------------------------------------------------------------------- override text
def _toml_value(key: str, raw: str) -> Any:
    """The TOML literal ``raw`` as a Python value (a bare word is a string)."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except RecursionError:
        raise ScenarioError(
            key, f"arrays nested more than {MAX_DEPTH} levels deep are not allowed"
        ) from None
    except ValueError as exc:  # TOMLDecodeError, or an integer beyond Python's int-text limit
        if not isinstance(exc, tomllib.TOMLDecodeError):
            raise ScenarioError(key, f"{show(raw)} is too large to represent") from None
        if raw and all(c.isalnum() or c in "-_." for c in raw) and not raw[0].isdigit():
            return raw  # a bare word is a string
        hint = "" if raw[:1] in "\"'[{" else " (quote a string: --set 'key=\"text\"')"
        raise ScenarioError(key, f"cannot read {show(raw)} as a TOML value{hint}") from None


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``dotted.key=value``; the value is a TOML literal, a bare word is a string.

    Raises
    ------
    ScenarioError
        When the text is not a string, has no ``=``, has an empty key, holds a control character
        (newline, NUL, ...), or its value is not a TOML literal or nests arrays too deeply.
    """
    if not isinstance(text, str):
        raise ScenarioError(
            "overrides", f"an override must be 'dotted.key=value', got {show(text)}"
        )
    if "=" not in text:
        check_text("overrides", text, "the override")
        raise ScenarioError(text, "an override must read dotted.key=value")
    key, _, raw = text.partition("=")
    check_text(key.strip(), key, "the key")
    check_text(key.strip(), raw)  # before stripping: a trailing "\r" or "\n" is refused too
    key = key.strip()
    raw = raw.strip()
    if not key:
        raise ScenarioError(text, "an override must read dotted.key=value")
    value = _toml_value(key, raw)
    check_depth(key, value)
    return key, value


def normalise_overrides(overrides: Any) -> list[tuple[str, Any]]:
    """Any accepted form of overrides -> a list of (dotted key, plain value) pairs.

    Parameters
    ----------
    overrides : str, mapping, iterable or None
        One ``"key=value"`` string; a dict ``{key: value}``; or an iterable whose items are
        ``"key=value"`` strings or ``(key, value)`` pairs. Values may be numpy scalars or arrays
        (converted to plain Python numbers and lists).

    Raises
    ------
    ScenarioError
        Naming ``"overrides"`` for a malformed argument or item, else the key at fault.
    """
    if overrides is None:
        return []
    if isinstance(overrides, str):
        items: list[Any] = [overrides]
    elif isinstance(overrides, bytes | bytearray):
        raise ScenarioError("overrides", "must be text ('key=value'), not bytes")
    elif isinstance(overrides, Mapping):
        items = list(overrides.items())
    else:
        try:
            items = list(overrides)
        except TypeError:
            raise ScenarioError(
                "overrides",
                "must be a 'key=value' string, a dict {key: value}, or an iterable of "
                f"'key=value' strings or (key, value) pairs; got a {type(overrides).__name__}",
            ) from None
    pairs = []
    for i, item in enumerate(items):
        if isinstance(item, str):
            key, value = parse_override(item)
        elif isinstance(item, tuple | list) and len(item) == 2:
            key, value = item
        else:
            raise ScenarioError(
                "overrides",
                f"item {i} must be a 'key=value' string or a (key, value) pair, got {show(item)}",
            )
        if not isinstance(key, str):
            raise ScenarioError("overrides", f"item {i}: the key must be a string, got {show(key)}")
        check_text(key, key, "the key")
        if isinstance(value, str):
            check_text(key, value)
        pairs.append((str(key), to_plain(key, value)))
    return pairs


# --------------------------------------------------------------------------- names
def check_name(key: str, name: Any) -> str:
    """Validate a scenario name (it becomes the default output folder ``out/<name>``).

    Raises
    ------
    ScenarioError
        Unless ``name`` is :data:`NAME_RULE`.
    """
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ScenarioError(
            key, f"must be {NAME_RULE} (it names the output folder), got {show(name)}"
        )
    return name


def safe_name(name: Any) -> str:
    """Map anything to a valid scenario name: a single folder name that cannot leave ``out/``.

    Runs of characters outside ``[A-Za-z0-9._-]`` become ``-``; leading ``.`` and ``-`` are
    dropped; the result is cut to 64 characters; an empty result is ``"scenario"``. A valid name
    is returned unchanged.

    Examples
    --------
    >>> safe_name("../../etc"), safe_name("my run/1"), safe_name("")
    ('etc', 'my-run-1', 'scenario')
    """
    try:
        text = name if isinstance(name, str) else str(name)
    except Exception:  # noqa: BLE001 (a str() that fails)
        text = ""
    if NAME_RE.fullmatch(text):
        return text
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", text[:1000]).lstrip(".-")[:64]
    return slug if NAME_RE.fullmatch(slug) else "scenario"
