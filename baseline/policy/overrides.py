"""Options dataclasses set from ``KEY=VALUE`` text (the CLIs' ``--policy`` and ``--vo``).

Values are read by the field's kind: ``true``/``false`` (also ``1/0``, ``yes/no``, ``on/off``) for
flags, numbers, words, ``none`` where a field may be None, comma-separated numbers for tuples
(empty: ``()``) and ``;``-separated groups of three for tuples of poses.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from baseline.errors import OptionsError


def override_options(options: Any, key: str, text: str) -> Any:
    """A copy of an options dataclass with one field read from text, as ``--policy`` reads them.

    The same reader as :meth:`ScriptedPolicyOptions.with_overrides` uses for a stage's fields, for
    any options dataclass (the benchmarks' ``--vo`` overrides of ``VisualOdometryOptions``).

    Args:
        options: an options dataclass instance.
        key: a field name, or a dotted path into nested options (``gait.zmp_inset``).
        text: the value (``true``/``false`` or ``yes``/``no`` for flags, numbers, ``none`` where
            the field may be None, comma-separated numbers for tuples).

    Returns:
        The new options, validated by their class.

    Raises:
        OptionsError: an unknown field (the message lists the class's fields), a value that does
            not read as the field's kind, or one the class rejects.
    """
    return override_nested(options, key.strip().split("."), text.strip(), key.strip())


def override_pairs(options: Any, pairs: Sequence[str]) -> Any:
    """``options`` with ``"KEY=VALUE"`` strings applied in turn (:func:`override_options`).

    Raises:
        OptionsError: a pair without ``=`` or key (the message lists the class's fields), or any
            error of :func:`override_options`.
    """
    from dataclasses import fields

    for pair in pairs:
        key, sep, text = str(pair).partition("=")
        if not sep or not key.strip():
            names = ", ".join(f.name for f in fields(options))
            raise OptionsError(f"{pair!r} is not KEY=VALUE; {type(options).__name__} has fields {names}")
        options = override_options(options, key, text)
    return options


def override_nested(options: Any, path: list[str], text: str, key: str) -> Any:
    """A copy of a stage's options dataclass with the field at ``path`` read from ``text``."""
    import typing
    from dataclasses import fields, is_dataclass, replace

    cls = type(options)
    names = [f.name for f in fields(options)]
    name = path[0]
    if name not in names:
        raise OptionsError(f"unknown option {key!r}: {cls.__name__} has fields {', '.join(names)}")
    hint = typing.get_type_hints(cls)[name]
    current = getattr(options, name)
    if len(path) == 1:
        if _dataclass_in(hint) is not None:
            if text.lower() == "none" and type(None) in typing.get_args(hint):
                value = None  # a stage part switched off (walking.balance=none, walking.pid=none)
            else:
                raise OptionsError(
                    f"option {key!r} holds an options dataclass: set one of its fields "
                    f"({key}.FIELD=VALUE){' or none' if type(None) in typing.get_args(hint) else ''}"
                )
        else:
            value = read_override(key, text, current, str(hint))
    else:
        if current is None:
            nested = _dataclass_in(hint)
            if nested is None:
                raise OptionsError(f"option {key!r}: {cls.__name__}.{name} holds no options dataclass")
            current = nested()
        if not is_dataclass(current):
            raise OptionsError(f"option {key!r}: {cls.__name__}.{name} holds no options dataclass")
        value = override_nested(current, path[1:], text, key)
    try:
        return replace(options, **{name: value})
    except (ValueError, TypeError) as exc:
        raise OptionsError(f"option {key}={text!r}: {exc}") from None


def _dataclass_in(hint: Any) -> type | None:
    """The options dataclass an annotation names (``X`` or ``X | None``), else None."""
    import typing
    from dataclasses import is_dataclass

    for candidate in (hint, *typing.get_args(hint)):
        if isinstance(candidate, type) and is_dataclass(candidate):
            return candidate
    return None


_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")


def read_override(key: str, text: str, default: Any, annotation: str) -> Any:
    """One ``--policy`` value read as the kind of ``default`` (see ``with_overrides``)."""

    def numbers(part: str) -> tuple[float, ...]:
        return tuple(float(v) for v in part.split(",")) if part.strip() else ()

    try:
        if text.lower() == "none" and "None" in annotation:
            return None
        if isinstance(default, bool):
            if text.lower() not in _TRUE + _FALSE:
                raise ValueError(f"not one of {_TRUE + _FALSE}")
            return text.lower() in _TRUE
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float) or (default is None and "float" in annotation):
            return float(text)
        if isinstance(default, str):
            return text
        if "tuple[tuple" in annotation:
            groups = tuple(numbers(group) for group in text.split(";") if group.strip())
            if any(len(g) != 3 for g in groups):
                raise ValueError("each ;-separated group needs 3 numbers (x [m], y [m], yaw [rad])")
            return groups
        if isinstance(default, tuple):
            values = numbers(text)
            if "..." not in annotation and len(values) != annotation.count("float"):
                raise ValueError(f"needs {annotation.count('float')} comma-separated numbers")
            return values
    except ValueError as exc:
        raise OptionsError(f"option {key}={text!r}: {exc}") from None
    raise OptionsError(f"option {key!r} cannot be set from text")  # pragma: no cover


def mapping_pairs(mapping: Any, prefix: str = "") -> list[str]:
    """A nested mapping (a YAML file's) as the ``KEY=VALUE`` pairs ``--policy`` reads.

    Nested mappings become dotted keys (``{"walking": {"hand_task": False}}`` ->
    ``walking.hand_task=false``); lists become comma-separated numbers, lists of lists
    ``;``-separated groups, None ``none``. One reader then validates both.

    Args:
        mapping: a mapping of option names to values or nested mappings.
        prefix: the dotted path of ``mapping`` itself.

    Returns:
        The pairs, in the mapping's order.

    Raises:
        OptionsError: a key that is not a string, or a value of an unsupported kind.
    """
    if not isinstance(mapping, dict):
        where = prefix or "the top level"
        raise OptionsError(f"options at {where} must be a mapping, got {type(mapping).__name__}")
    pairs: list[str] = []
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise OptionsError(f"option key {key!r} at {prefix or 'the top level'} is not a name")
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            pairs += mapping_pairs(value, path)
        else:
            pairs.append(f"{path}={_as_text(path, value)}")
    return pairs


def _as_text(path: str, value: Any) -> str:
    """One mapping value as ``--policy`` text."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float | str):
        return str(value)
    if isinstance(value, list | tuple):
        if all(isinstance(v, list | tuple) for v in value) and value:
            return ";".join(",".join(str(x) for x in group) for group in value)
        return ",".join(str(v) for v in value)
    raise OptionsError(f"option {path}: a value of kind {type(value).__name__} cannot be read")
