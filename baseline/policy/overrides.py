"""Options dataclasses set from ``KEY=VALUE`` text (the CLIs' ``--policy`` and ``--vo``).

The reader is the env's and the baseline's one (:mod:`envs.options_io`), raising
:class:`~baseline.errors.OptionsError`. Values are read by the field's kind: ``true``/``false``
(also ``1/0``, ``yes/no``, ``on/off``) for flags, numbers, words, ``none`` where a field may be
None, comma-separated numbers for tuples (empty: ``()``) and ``;``-separated groups of three for
tuples of poses.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from baseline.errors import OptionsError
from envs.options_io import from_mapping, path_mapping, read_text


def override_options(options: Any, key: str, text: str) -> Any:
    """A copy of an options dataclass with one field read from text, as ``--policy`` reads them.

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
    key, text = key.strip(), text.strip()
    return from_mapping(options, path_mapping(options, key, text, OptionsError), f"option {key}={text!r}",
                        OptionsError)  # fmt: skip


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


def read_override(key: str, text: str, default: Any, hint: Any) -> Any:
    """One ``--policy`` value read as the kind of its field (:func:`envs.options_io.read_text`)."""
    return read_text(key, text, default, hint, OptionsError)
