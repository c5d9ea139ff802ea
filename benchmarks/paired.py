"""Two ``benchmarks.robustness`` runs compared on the episodes they share (before and after a change).

    python -m benchmarks.paired BEFORE.json AFTER.json [--json PATH]

Episodes are matched by map, reset seed and fault set (the protocols must agree); the table gives
each run's success over the shared episodes with its Wilson interval, the paired 2 x 2 counts and
the exact McNemar p-value. Its JSON renders like a robustness run's (``benchmarks.report``): the
variants are ``before`` and ``after``, the runs' commits beside them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from benchmarks.common import commit, machine_description, parser, print_table
from benchmarks.robustness import summary_row
from benchmarks.stats import paired_table


class PairingError(ValueError):
    """Two runs that cannot be compared: different protocols, or no shared episode."""


def _key(record: dict[str, Any]) -> tuple[str, int, str]:
    return str(record["map"]), int(record["seed"]), str(record["faults"])


def pair_runs(before: dict[str, Any], after: dict[str, Any]) -> dict[str, Any]:
    """The shared episodes of two runs' base variants, their summaries and the paired table.

    Args:
        before: a ``benchmarks.robustness`` results payload.
        after: another, on the same protocol.

    Returns:
        ``episodes`` (both runs' shared records, ``variant`` set to ``before`` / ``after``) and
        ``summary`` (``rows`` per variant and fault set, and ``paired``).

    Raises:
        PairingError: the protocols differ or no episode is shared.
    """
    if before.get("protocol") != after.get("protocol"):
        raise PairingError(f"protocols differ: {before.get('protocol')} against {after.get('protocol')}")
    runs = {}
    for name, payload in (("before", before), ("after", after)):
        runs[name] = {_key(r): {**r, "variant": name} for r in payload.get("episodes", [])
                      if r.get("variant", "base") == "base"}  # fmt: skip
    shared = [k for k in runs["before"] if k in runs["after"]]
    if not shared:
        raise PairingError("the runs share no episode (map, seed, fault set)")
    episodes = [runs[name][k] for name in ("before", "after") for k in shared]
    rows = []
    for name in ("before", "after"):
        mine = [runs[name][k] for k in shared]
        for faults in dict.fromkeys(r["faults"] for r in mine):
            group = [r for r in mine if r["faults"] == faults]
            rows.append(summary_row(name, faults, "all", group))
    t = paired_table([bool(runs["before"][k]["success"]) for k in shared],
                     [bool(runs["after"][k]["success"]) for k in shared])  # fmt: skip
    paired = {"variant": f"after ({after.get('commit')}) against before ({before.get('commit')})",
              "both_success": t.both_success, "base_only": t.base_only, "variant_only": t.variant_only,
              "both_fail": t.both_fail, "p_value": t.p_value}  # fmt: skip
    return {"episodes": episodes, "summary": {"rows": rows, "paired": paired}}


def main(argv: list[str] | None = None) -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    args = p.parse_args(argv)
    try:
        before, after = (json.loads(path.read_text()) for path in (args.before, args.after))
        result = pair_runs(before, after)
    except (OSError, json.JSONDecodeError, PairingError) as exc:
        p.error(str(exc))
    s = result["summary"]
    header = ["run", "faults", "episodes", "successes", "Wilson 95 %"]
    print_table("Success on the shared episodes", header,
                [[r["variant"], r["faults"], r["episodes"], r["successes"],
                  f"{100 * r['wilson_low']:.0f}-{100 * r['wilson_high']:.0f} %"]
                 for r in s["rows"]])  # fmt: skip
    q = s["paired"]
    header = ["both succeed", "before only", "after only", "both fail", "exact McNemar p"]
    print_table("Paired", header,
                [[q["both_success"], q["base_only"], q["variant_only"], q["both_fail"],
                  q["p_value"]]])  # fmt: skip
    if args.json is not None:
        command = "python -m benchmarks.paired " + " ".join(sys.argv[1:] if argv is None else argv)
        payload = {"machine": machine_description(), "command": command, "commit": commit(),
                   "protocol": before.get("protocol"), **result}  # fmt: skip
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(payload, indent=1, default=float))
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
