"""Options dataclasses read from mappings (YAML files, keyword arguments) and ``KEY=VALUE`` text.

One reader serves the env's options (``configs/env/*.yaml``, ``parallel_env(**kwargs)``, the CLIs'
``--env``) and the baseline's (``configs/baseline/*.yaml``, ``--policy``):

- :func:`from_mapping` applies a nested mapping to an options dataclass (or its defaults): a
  mapping under a field that holds options nests into them; lists become tuples; a value of the
  wrong kind or an unknown key fails naming the valid ones.
- :func:`apply_pairs` reads ``KEY=VALUE`` strings into such a mapping, each value by the kind of its
  field, then applies it with :func:`from_mapping`. Flags read ``true``/``false`` (also ``1/0``,
  ``yes/no``, ``on/off``); numbers, words and ``none`` where a field may be None; comma-separated
  numbers for tuples (empty: ``()``) and ``;``-separated groups of three for tuples of poses; a
  field typed ``Any`` (a number or a ``(low, high)`` range of the env's faults) reads as YAML
  (``0.01``, ``[0.005, 0.02]``). A dotted key sets a field of nested options.

Every function takes the package's error class, so the env raises its ``ConfigError`` and the
baseline its ``OptionsError`` (both ``ValueError``).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")


def as_tuples(value: Any) -> Any:
    """Lists (from YAML or JSON) as tuples, nested ones included."""
    if isinstance(value, list | tuple):
        return tuple(as_tuples(v) for v in value)
    return value


def options_class_in(hint: Any) -> type | None:
    """The options dataclass an annotation names (``X`` or ``X | None``), else None."""
    for candidate in (hint, *typing.get_args(hint)):
        if isinstance(candidate, type) and dataclasses.is_dataclass(candidate):
            return candidate
    return None


def field_hints(cls: type) -> dict[str, Any]:
    """The fields' annotations of an options dataclass, evaluated; ``Any`` where one cannot be.

    (A name imported only for type checkers cannot be evaluated; such a field that holds options
    is recognised by its current value instead.)
    """
    try:
        return typing.get_type_hints(cls)
    except NameError:
        import sys

        space = vars(sys.modules[cls.__module__])
        hints = {}
        for f in dataclasses.fields(cls):
            try:
                hints[f.name] = eval(f.type, space) if isinstance(f.type, str) else f.type  # noqa: S307
            except NameError:
                hints[f.name] = Any
        return hints


def _options_class(hint: Any, current: Any) -> type | None:
    """The options dataclass a field holds: from its annotation, else from its current value."""
    found = options_class_in(hint)
    if found is None and dataclasses.is_dataclass(current) and not isinstance(current, type):
        return type(current)
    return found


_UnionType = type(int | None)


def _kind_error(where: str, value: Any, hint: Any) -> str | None:
    """Why ``value`` is not of the kind ``hint`` names (None when it is, or no kind is checked)."""
    args = typing.get_args(hint)
    optional = type(None) in args
    if value is None:
        return None if optional or hint is Any else f"{where} may not be none"
    union = typing.get_origin(hint) in (typing.Union, _UnionType)
    core = [a for a in args if a is not type(None)] if union else [hint]
    if len(core) != 1:
        return None
    kind = core[0]
    origin = typing.get_origin(kind) or kind
    if kind is bool and not isinstance(value, bool):
        return f"{where} is a flag (true or false), got {value!r}"
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        return f"{where} is a whole number, got {value!r}"
    if kind is float and (isinstance(value, bool) or not isinstance(value, int | float)):
        return f"{where} is a number, got {value!r}"
    if kind is str and not isinstance(value, str):
        return f"{where} is a word, got {value!r}"
    if origin is tuple and not isinstance(value, tuple):
        return f"{where} is a list, got {value!r}"
    return None


def from_mapping(base: Any, values: Any, where: str, error: type[Exception], prefix: str = "") -> Any:
    """Options ``base`` (an instance, or a class for its defaults) with a nested mapping applied.

    Args:
        base: an options dataclass instance, or the class.
        values: a mapping of field names to values; a mapping under a field that holds options
            applies to those options (the instance's, or their class's defaults where it is None).
            An instance of the class itself is returned as it is.
        where: the options' name in messages (``CotransportOptions``, ``policy options file X``).
        error: the exception class raised.
        prefix: the dotted path of ``values`` below ``where`` (messages name keys by it).

    Returns:
        The new options, validated by their class.

    Raises:
        error: not a mapping, an unknown key (the message lists the valid ones), a value of the
            wrong kind, or one the class rejects.
    """
    cls = base if isinstance(base, type) else type(base)
    if isinstance(values, cls):
        return values
    at = f"{prefix}." if prefix else ""
    if not isinstance(values, Mapping):
        raise error(f"{where}: {prefix or 'the options'} must be a mapping, got {type(values).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(f"{at}{k}" for k in values if k not in names)
    if unknown:
        level = f" of {prefix}" if prefix else ""
        raise error(f"{where}: unknown option(s) {unknown}; valid options{level}: {sorted(names)}")
    hints = field_hints(cls)
    changes: dict[str, Any] = {}
    for key, value in values.items():
        current = _default_of(cls, key) if isinstance(base, type) else getattr(base, key)
        nested = _options_class(hints[key], current)
        if nested is not None and isinstance(value, Mapping):
            start = current if dataclasses.is_dataclass(current) else nested
            value = from_mapping(start, value, where, error, f"{at}{key}")
        elif nested is not None:
            may_be_none = type(None) in typing.get_args(hints[key])
            if not (isinstance(value, nested) or (value is None and may_be_none)):
                raise error(f"{where}: {at}{key} holds {nested.__name__}: give a mapping of its fields, "
                            f"got {value!r}")  # fmt: skip
        else:
            value = as_tuples(value)
            problem = _kind_error(f"{where}: {at}{key}", value, hints[key])
            if problem is not None:
                raise error(problem)
            if hints[key] in (float, float | None) and type(value) is int:
                value = float(value)
        changes[key] = value
    try:
        return cls(**changes) if isinstance(base, type) else dataclasses.replace(base, **changes)
    except (TypeError, ValueError) as exc:
        raise error(f"{where}: {at}{exc}" if prefix else f"{where}: {exc}") from None


def read_text(key: str, text: str, default: Any, hint: Any, error: type[Exception]) -> Any:
    """One ``KEY=VALUE`` value read as the kind of its field (``hint``, ``default``)."""
    annotation = str(hint)

    def numbers(part: str) -> tuple[float, ...]:
        return tuple(float(v) for v in part.split(",")) if part.strip() else ()

    try:
        if text.lower() == "none" and ("None" in annotation or hint is Any):
            return None
        if "Any" in annotation:  # a number or a (low, high) range, or entries of them
            return as_tuples(yaml.safe_load(text))
        if isinstance(default, bool) or hint is bool:
            if text.lower() not in _TRUE + _FALSE:
                raise ValueError(f"not one of {_TRUE + _FALSE}")
            return text.lower() in _TRUE
        if isinstance(default, int) or hint is int:
            return int(text)
        if isinstance(default, float) or "float" in annotation and "tuple" not in annotation:
            return float(text)
        if isinstance(default, str) or hint is str or "Literal" in annotation:
            return text
        if "tuple[tuple" in annotation:
            groups = tuple(numbers(group) for group in text.split(";") if group.strip())
            if any(len(g) != 3 for g in groups):
                raise ValueError("each ;-separated group needs 3 numbers (x [m], y [m], yaw [rad])")
            return groups
        if isinstance(default, tuple) or "tuple" in annotation:
            values = numbers(text)
            if "..." not in annotation and len(values) != annotation.count("float"):
                raise ValueError(f"needs {annotation.count('float')} comma-separated numbers")
            return values
        return as_tuples(yaml.safe_load(text))
    except (ValueError, yaml.YAMLError) as exc:
        raise error(f"option {key}={text!r}: {exc}") from None


def path_mapping(
    base: Any, key: str, text: str, error: type[Exception], name: str | None = None
) -> dict[str, Any]:
    """``KEY=VALUE`` as the nested mapping it stands for (``a.b=1`` -> ``{"a": {"b": 1}}``), read by kind.

    Raises:
        error: an unknown key (the message lists the fields at that level), a key that names
            options rather than one of their fields, or a value that does not read as its kind.
            Messages name the key as ``name`` (default: ``key``).
    """
    return _path_value(base, key.split("."), text, name or key, error)


def _path_value(base: Any, path: list[str], text: str, key: str, error: type[Exception]) -> Any:
    cls = base if isinstance(base, type) else type(base)
    names = [f.name for f in dataclasses.fields(cls)]
    name = path[0]
    if name not in names:
        raise error(f"unknown option {key!r}: {cls.__name__} has fields {', '.join(names)}")
    hint = field_hints(cls)[name]
    current = _default_of(cls, name) if isinstance(base, type) else getattr(base, name)
    nested = _options_class(hint, current)
    if len(path) > 1:
        if nested is None:
            raise error(f"option {key!r}: {cls.__name__}.{name} holds no options dataclass")
        start = current if dataclasses.is_dataclass(current) else nested
        return {name: _path_value(start, path[1:], text, key, error)}
    if nested is not None:
        optional = type(None) in typing.get_args(hint)
        if text.lower() == "none" and optional:
            return {name: None}  # a stage part switched off (walking.balance=none, walking.pid=none)
        raise error(
            f"option {key!r} holds an options dataclass: set one of its fields "
            f"({key}.FIELD=VALUE){' or none' if optional else ''}"
        )
    return {name: read_text(key, text, current, hint, error)}


def _default_of(cls: type, name: str) -> Any:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _merge(into: dict[str, Any], update: Mapping[str, Any]) -> None:
    """``update`` merged into ``into``: nested mappings add up, a later value wins."""
    for k, v in update.items():
        if isinstance(v, Mapping) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = dict(v) if isinstance(v, Mapping) else v


def pairs_mapping(base: Any, pairs: Sequence[str], error: type[Exception]) -> dict[str, Any]:
    """``KEY=VALUE`` strings read into the nested mapping they stand for (later pairs win).

    Raises:
        error: a pair without ``=`` or key, an unknown key, or a value that does not read as its
            field's kind.
    """
    cls = base if isinstance(base, type) else type(base)
    mapping: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = str(pair).partition("=")
        if not sep or not key.strip():
            names = ", ".join(f.name for f in dataclasses.fields(cls))
            raise error(f"{pair!r} is not KEY=VALUE; {cls.__name__} has fields {names}")
        _merge(mapping, _path_value(base, key.strip().split("."), text.strip(), key.strip(), error))
    return mapping


def apply_pairs(base: Any, pairs: Sequence[str], where: str, error: type[Exception]) -> Any:
    """``base`` with ``KEY=VALUE`` strings applied (:func:`pairs_mapping`, then :func:`from_mapping`)."""
    return from_mapping(base, pairs_mapping(base, pairs, error), where, error)
