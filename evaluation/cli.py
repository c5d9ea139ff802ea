"""Command-line plumbing shared by the evaluation and the benchmarks: options from text, tables."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def add_policy_argument(p: argparse.ArgumentParser) -> None:
    """Adds ``--policy-config PATH`` and ``--policy KEY=VALUE`` (repeatable, applied after it)."""
    p.add_argument(
        "--policy-config", type=Path, default=None, metavar="PATH",
        help="a YAML file of ScriptedPolicyOptions fields (configs/baseline/), read as --policy pairs",
    )  # fmt: skip
    p.add_argument(
        "--policy", action="append", default=[], metavar="KEY=VALUE",
        help="override a ScriptedPolicyOptions field (repeatable), e.g. --policy mirrored_gait=true "
        "or a stage's field, --policy walking.gait.zmp_inset=0.02",
    )  # fmt: skip


def add_env_argument(p: argparse.ArgumentParser) -> None:
    """Adds ``--env KEY=VALUE`` (repeatable): ``cotransport_v1`` options for every episode."""
    p.add_argument(
        "--env", action="append", default=[], metavar="KEY=VALUE",
        help="a cotransport_v1 option for every episode (repeatable; values read by the option's "
        "kind, as --policy reads them, ranges as YAML lists), e.g. --env camera_rate_hz=7.5",
    )  # fmt: skip


def env_options(p: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """The ``--env`` options as a (nested) mapping; a malformed, unknown or invalid one exits naming it.

    Each value is read by its field's kind, as ``--policy`` reads the policy's (:mod:`envs.options_io`);
    a dotted key sets a field of nested options (``faults.depth_noise_std=0.01``).
    """
    from envs.config import CotransportOptions
    from envs.errors import ConfigError
    from envs.options_io import from_mapping, pairs_mapping
    from evaluation.episode import EPISODE_ENV_OPTIONS

    for pair in args.env:
        key = pair.partition("=")[0].strip().split(".")[0]
        if key in EPISODE_ENV_OPTIONS:
            p.error(f"--env {key}: set by the benchmark (its maps, faults and time limit)")
    try:
        values = pairs_mapping(CotransportOptions, args.env, ConfigError)
        from_mapping(CotransportOptions, values, "--env", ConfigError)
    except ConfigError as exc:
        p.error(f"--env: {exc}")
    return values


def policy_options(p: argparse.ArgumentParser, args: argparse.Namespace) -> Any:
    """The ``ScriptedPolicyOptions`` of ``--policy``; a bad override exits with the parser's error."""
    from baseline.errors import OptionsError
    from baseline.policy import ScriptedPolicyOptions

    try:
        config = getattr(args, "policy_config", None)
        base = ScriptedPolicyOptions() if config is None else ScriptedPolicyOptions.from_yaml(config)
        return base.with_overrides(args.policy)
    except OptionsError as exc:
        p.error(str(exc))


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Prints a fixed-width table to stdout.

    Args:
        title: a line printed above the table.
        header: column names.
        rows: table rows (numbers are formatted with 4 significant digits).
    """

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    text = [[cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in text)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for r in text:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
