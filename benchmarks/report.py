"""Renders the committed benchmark results (``results/*.json``) into the README's Markdown tables.

``python -m benchmarks.report [--check] [--readme PATH ...] [--results results]``

The documents (by default ``README.md`` and ``docs/results.md``, the fuller tables; ``--readme``,
repeatable, names others) quote a results file ``results/NAME.json`` between the marker lines
``<!-- report:NAME -->`` and ``<!-- /report:NAME -->``. Without ``--check`` the blocks are rewritten
in place (everything outside them stays byte-identical) and the updated ones are printed; with
``--check`` nothing is written and the exit status is 1 when a block differs from what its JSON
renders, or quotes a JSON that does not exist. A JSON the README does not quote is listed as
"not quoted".

The success intervals and the McNemar p-value are recomputed from the counts with
:mod:`benchmarks.stats`, so the figures shown always agree with the counts shown.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from benchmarks.paper_figures import TABLE4
from benchmarks.report_blocks import (
    MISSING,
    estimator_table,
    is_estimator_comparison,
    is_residual_comparison,
    is_stages_comparison,
    markdown_table,
    residual_table,
    stages_table,
)
from benchmarks.stats import mcnemar_exact, pooled_moments, wilson_interval

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = (ROOT / "README.md", ROOT / "docs" / "results.md")
"""The documents whose quoted blocks are rendered by default: the README's summary, the fuller tables."""
CONFIDENCE = 0.95
SUCCESS_CAUSES = frozenset({"delivered"})
"""Episode causes that are successes: the table's "failure causes" leaves them out."""
"""The cell of a figure with no measurement (null or NaN in the JSON)."""

_MARKER = re.compile(r"<!-- (?P<end>/?)report:(?P<name>[A-Za-z0-9_.-]+) -->")
_COLUMNS = (
    ("faults", "---"),
    ("map", "---"),
    ("episodes", "---:"),
    ("success", "---"),
    ("failure causes", "---"),
    ("final error median / p90 [cm]", "---:"),
    ("min clearance median [cm]", "---:"),
    ("max tracking p90 [cm]", "---:"),
    ("time median [s]", "---:"),
    ("RTF median", "---:"),
)


class ReportError(Exception):
    """A README's markers or a results file cannot be rendered; the message names the culprit."""


class Block(NamedTuple):
    """One quoted block of the README.

    Attributes:
        name: The quoted results file's stem (``results/NAME.json``).
        start: The offset (characters) of the block's content, just after the opening marker.
        end: The offset (characters) of the closing marker, just after the content.
    """

    name: str
    start: int
    end: int


@dataclass(frozen=True)
class CheckResult:
    """How the README's blocks compare with the results files.

    Attributes:
        stale: Blocks whose content differs from what their JSON renders, in README order.
        missing: Blocks whose JSON does not exist, in README order.
        unquoted: Results files no block quotes, sorted.
    """

    stale: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    unquoted: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when every block matches its JSON (unquoted results files are allowed)."""
        return not self.stale and not self.missing


# --- markers ---------------------------------------------------------------------------------------


def _line_of(text: str, offset: int) -> int:
    """The 1-based line number of a character offset."""
    return text.count("\n", 0, offset) + 1


def find_blocks(text: str) -> list[Block]:
    """The README's quoted blocks, in order.

    Args:
        text: The README's text.

    Returns:
        One block per marker pair.

    Raises:
        ReportError: If a marker is unpaired, or blocks nest or interleave (the message gives the line).
    """
    blocks: list[Block] = []
    opening: re.Match[str] | None = None
    for marker in _MARKER.finditer(text):
        name, line = marker["name"], _line_of(text, marker.start())
        if not marker["end"]:
            if opening is not None:
                raise ReportError(
                    f"README line {line}: block {name!r} opens inside block {opening['name']!r}"
                )
            opening = marker
        elif opening is None or opening["name"] != name:
            raise ReportError(f"README line {line}: closing marker of block {name!r} without its opening one")
        else:
            blocks.append(Block(name, opening.end(), marker.start()))
            opening = None
    if opening is not None:
        line = _line_of(text, opening.start())
        raise ReportError(f"README line {line}: block {opening['name']!r} is never closed")
    return blocks


# --- cells -----------------------------------------------------------------------------------------


def _number(value: Any) -> float | None:
    """A figure as a float, or None when it is missing (null or NaN)."""
    if value is None or isinstance(value, bool):
        return None
    number = float(value)
    return None if math.isnan(number) else number


def _fixed(value: Any, digits: int, scale: float = 1.0) -> str:
    """A figure times ``scale`` with ``digits`` decimals, or the missing mark."""
    number = _number(value)
    return MISSING if number is None else f"{number * scale:.{digits}f}"


def _cm(value: Any) -> str:
    """A length given in metres, shown in centimetres with one decimal."""
    return _fixed(value, 1, 100.0)


def _count(row: Mapping[str, Any], key: str) -> int:
    """An integer count of a summary row (a JSON writer may have stored it as a float)."""
    if key not in row:
        raise ReportError(f"a summary row has no {key!r}: {dict(row)!r}")
    value = row[key]
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise ReportError(f"a summary row's {key!r} is not a count: {value!r}")
    return value


def success_cell(successes: int, episodes: int) -> str:
    """The success count with its rate and Wilson interval, e.g. ``7/10 (70 %, 95 % CI 40-89 %)``.

    Args:
        successes: Successful episodes.
        episodes: All episodes; 0 shows the bare ``0/0``.

    Returns:
        The cell's text, percentages rounded to integers.
    """
    if episodes == 0:
        return f"{successes}/{episodes}"
    low, high = wilson_interval(successes, episodes, CONFIDENCE)
    level = f"{100 * CONFIDENCE:.0f}"
    rate = 100 * successes / episodes
    return f"{successes}/{episodes} ({rate:.0f} %, {level} % CI {100 * low:.0f}-{100 * high:.0f} %)"


def causes_cell(causes: Mapping[str, Any] | None) -> str:
    """The failure causes with their counts, most frequent first, e.g. ``collision 2, fall 1``."""
    failures = [(name, int(n)) for name, n in (causes or {}).items() if name not in SUCCESS_CAUSES and n]
    failures.sort(key=lambda item: (-item[1], item[0]))
    return ", ".join(f"{name} {n}" for name, n in failures) or MISSING


# --- tables ----------------------------------------------------------------------------------------


def _row_cells(row: Mapping[str, Any]) -> list[str]:
    """The cells of one summary row, in the order of ``_COLUMNS``."""
    if "map" not in row or "faults" not in row:
        raise ReportError(f"a summary row has no 'map' or 'faults': {dict(row)!r}")
    episodes, successes = _count(row, "episodes"), _count(row, "successes")
    if successes > episodes:
        raise ReportError(f"a summary row has {successes} successes out of {episodes} episodes")
    median, p90 = _cm(row.get("final_error_median_m")), _cm(row.get("final_error_p90_m"))
    final = MISSING if median == p90 == MISSING else f"{median} / {p90}"
    return [
        str(row["faults"]),
        str(row["map"]),
        str(episodes),
        success_cell(successes, episodes),
        causes_cell(row.get("causes")),
        final,
        _cm(row.get("min_clearance_median_m")),
        _cm(row.get("track_error_max_p90_m")),
        _fixed(row.get("time_median_s"), 1),
        _fixed(row.get("rtf_median"), 2),
    ]


MAX_MAP_ROWS = 6
"""Beyond this many maps in a run, a block shows only each variant's and fault set's totals."""


def summary_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The summary rows' table lines, in the JSON's order; a variant column leads when there are several.

    Over ``MAX_MAP_ROWS`` maps (a sweep of generated rooms), only the ``all`` rows are shown: one
    room's single episode says little, and the JSON keeps them.
    """
    maps = {str(row.get("map")) for row in rows} - {"all"}
    if len(maps) > MAX_MAP_ROWS:
        rows = [row for row in rows if str(row.get("map")) == "all"]
    variants = list(dict.fromkeys(str(row.get("variant", "base")) for row in rows))
    header = [name for name, _ in _COLUMNS]
    align = [a for _, a in _COLUMNS]
    cells = [_row_cells(row) for row in rows]
    if len(variants) > 1:
        header, align = ["variant", *header], ["---", *align]
        cells = [[str(row.get("variant", "base")), *c] for row, c in zip(rows, cells, strict=True)]
    return markdown_table(header, align, cells)


def _p_value(p: float) -> str:
    """A p-value with three significant digits (scientific below 0.001)."""
    return f"{p:.3g}" if p >= 1e-3 else f"{p:.1e}"


def paired_table(paired: Mapping[str, Any]) -> list[str]:
    """The lines of the paired comparison: its 2x2 counts and the exact McNemar p-value."""
    b, c = _count(paired, "base_only"), _count(paired, "variant_only")
    both, neither = _count(paired, "both_success"), _count(paired, "both_fail")
    variant = str(paired.get("variant", "variant"))
    intro = f"Paired comparison of `{variant}` with the base over the same {both + b + c + neither} episodes:"
    header = ["both succeed", "base only", "variant only", "both fail", "exact McNemar p (two-sided)"]
    row = [str(both), str(b), str(c), str(neither), _p_value(mcnemar_exact(b, c))]
    return [intro, "", *markdown_table(header, ["---:"] * len(header), [row])]


def soak_table(payload: Mapping[str, Any]) -> list[str]:
    """The Markdown table of a ``benchmarks.soak`` result: exceptions, NaNs, memory growth."""
    header = ["episodes", "simulated [h]", "exceptions", "NaN ticks", "resident memory [MB]",
              "growth [MB per simulated hour]"]  # fmt: skip
    row = [
        str(payload["episodes_run"]),
        _fixed(payload["simulated_s"] / 3600.0, 2),
        str(payload["exceptions"]),
        str(payload["nan_ticks"]),
        f"{_fixed(payload['rss_first_mb'], 0)} -> {_fixed(payload['rss_last_mb'], 0)}",
        _fixed(payload["memory_growth_mb_per_simulated_hour"], 1),
    ]
    return markdown_table(header, ["---:"] * len(header), [row])


_SYNC_AXES = (("x", "X [mm]", 1e3), ("y", "Y [mm]", 1e3), ("yaw", "yaw [mrad]", 1e3))


def sync_table(episodes: Sequence[Mapping[str, Any]]) -> list[str]:
    """Table 4 over the episodes: the sync error's mean and std per axis, beside the paper's.

    Each episode's mean and std (ground truth, ``sync_x_mean`` ...) are pooled with equal weight
    per episode (:func:`benchmarks.stats.pooled_moments`), per variant and fault set.

    Args:
        episodes: the results' episode records.

    Returns:
        The table's lines (empty when no episode has a sync error).
    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for e in episodes:
        groups.setdefault((str(e.get("variant", "base")), str(e.get("faults", ""))), []).append(e)
    header = ["variant", "faults", "episodes"] + [f"{label} mean / std" for _, label, _ in _SYNC_AXES]
    rows = []
    for (variant, faults), group in groups.items():
        cells = []
        for axis, _, scale in _SYNC_AXES:
            pooled = pooled_moments((e.get(f"sync_{axis}_mean"), e.get(f"sync_{axis}_std")) for e in group)
            text = MISSING if pooled is None else f"{pooled.mean * scale:.2f} / {pooled.std * scale:.2f}"
            cells.append(text)
        if all(c == MISSING for c in cells):
            continue
        rows.append([variant, faults, str(len(group)), *cells])
    if not rows:
        return []
    paper = TABLE4["reflection+visual"]
    rows.append(["paper, Table 4", "real robots", "—", *(f"{paper[a][0] * k:.2f} / {paper[a][1] * k:.2f}"
                                                        for a, _, k in _SYNC_AXES)])  # fmt: skip
    intro = "Synchronisation error against ground truth (Table 4), pooled over the episodes:"
    return [intro, "", *markdown_table(header, ["---", "---", "---:", "---:", "---:", "---:"], rows)]


def _provenance(payload: Mapping[str, Any]) -> str:
    """The line naming the command, the commit and the CPU that produced the results."""
    machine = payload.get("machine") or {}
    for key, value in (("command", payload.get("command")), ("commit", payload.get("commit"))):
        if not value:
            raise ReportError(f"the results have no {key!r}")
    if not machine.get("cpu"):
        raise ReportError("the results have no 'machine.cpu'")
    cores = f" ({machine['cores']} cores)" if machine.get("cores") else ""
    command = re.sub(r"\S*/(results/\S+)", r"\1", str(payload["command"]))  # the repo-relative path
    return f"Measured by `{command}` at commit `{payload['commit']}` on {machine['cpu']}{cores}:"


def render_block(payload: Mapping[str, Any]) -> str:
    """The Markdown of one results file: its provenance line, its summary table, its paired comparison.

    Args:
        payload: The results JSON, as ``benchmarks.robustness`` writes it (``machine``, ``command``,
            ``commit``, ``summary.rows`` and the optional ``summary.paired``).

    Returns:
        The Markdown, without a trailing newline.

    Raises:
        ReportError: If the payload lacks the summary, the provenance or a row's counts.
    """
    if "memory_growth_mb_per_simulated_hour" in payload:
        return "\n".join([_provenance(payload), "", *soak_table(payload)])
    if is_stages_comparison(payload):
        return "\n".join([_provenance(payload), "", *stages_table(payload)])
    if is_residual_comparison(payload):
        return "\n".join([_provenance(payload), "", *residual_table(payload)])
    if is_estimator_comparison(payload):
        from baseline.sync.feedback_options import VisualFeedbackOptions

        default = VisualFeedbackOptions().estimator
        return "\n".join([_provenance(payload), "", *estimator_table(payload, default)])
    summary = payload.get("summary")
    if not isinstance(summary, Mapping) or not isinstance(summary.get("rows"), list):
        raise ReportError("the results have no 'summary' with its 'rows' (re-run the benchmark)")
    lines = [_provenance(payload), "", *summary_table(summary["rows"])]
    if summary.get("paired"):
        lines += ["", *paired_table(summary["paired"])]
    sync = sync_table(payload.get("episodes") or [])
    if sync:
        lines += ["", *sync]
    return "\n".join(lines)


def block_text(payload: Mapping[str, Any]) -> str:
    """What a block holds between its markers: the rendered Markdown framed by blank lines."""
    return "\n\n" + render_block(payload) + "\n\n"


# --- README ----------------------------------------------------------------------------------------


def _rendered(name: str, results: Mapping[str, Mapping[str, Any]]) -> str:
    """The block text of one results file; a rendering error names the file."""
    try:
        return block_text(results[name])
    except ReportError as exc:
        raise ReportError(f"{name}.json: {exc}") from None
    except (TypeError, ValueError, AttributeError) as exc:
        raise ReportError(f"{name}.json: malformed results ({exc})") from None


def check_readme(text: str, results: Mapping[str, Mapping[str, Any]]) -> CheckResult:
    """Compares the README's blocks with what their results render, without changing anything.

    Args:
        text: The README's text.
        results: The results payloads by file stem.

    Returns:
        The stale and missing blocks and the unquoted results.

    Raises:
        ReportError: If the markers are malformed or a quoted results file cannot be rendered.
    """
    check = CheckResult()
    blocks = find_blocks(text)
    for block in blocks:
        if block.name not in results:
            bucket = check.missing
        elif text[block.start : block.end] != _rendered(block.name, results):
            bucket = check.stale
        else:
            continue
        if block.name not in bucket:
            bucket.append(block.name)
    quoted = {block.name for block in blocks}
    check.unquoted.extend(sorted(name for name in results if name not in quoted))
    return check


def update_readme(text: str, results: Mapping[str, Mapping[str, Any]]) -> tuple[str, list[str]]:
    """Rewrites the README's blocks from their results, leaving the text outside them unchanged.

    Args:
        text: The README's text.
        results: The results payloads by file stem.

    Returns:
        The new text and the names of the blocks whose content changed, in README order.

    Raises:
        ReportError: If the markers are malformed, a block's results are missing (the message names
            ``NAME.json``), or they cannot be rendered.
    """
    blocks = find_blocks(text)
    missing = [f"{b.name}.json" for b in blocks if b.name not in results]
    if missing:
        raise ReportError(f"README blocks quote missing results: {', '.join(dict.fromkeys(missing))}")
    pieces, updated, cursor = [], [], 0
    for block in blocks:
        content = _rendered(block.name, results)
        if text[block.start : block.end] != content and block.name not in updated:
            updated.append(block.name)
        pieces += [text[cursor : block.start], content]
        cursor = block.end
    pieces.append(text[cursor:])
    return "".join(pieces), updated


def load_results(directory: Path) -> dict[str, dict[str, Any]]:
    """The results payloads of ``directory/*.json`` by file stem; a missing directory holds none.

    Raises:
        ReportError: If a file is not a JSON object (the message names it).
    """
    results: dict[str, dict[str, Any]] = {}
    for path in sorted(directory.glob("*.json")) if directory.is_dir() else []:
        try:
            payload = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ReportError(f"{path}: unreadable results ({exc})") from None
        if not isinstance(payload, dict):
            raise ReportError(f"{path}: the results are not a JSON object")
        results[path.stem] = payload
    return results


# --- command line ----------------------------------------------------------------------------------


def _arguments(argv: Sequence[str] | None) -> argparse.Namespace:
    """The parsed command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 when a block is stale; write nothing")
    p.add_argument(
        "--readme",
        type=Path,
        action="append",
        default=None,
        help="a document to render into (repeatable; default: README.md and docs/results.md)",
    )
    p.add_argument("--results", type=Path, default=ROOT / "results", help="the directory of results JSON")
    return p.parse_args(argv)


def _run(args: argparse.Namespace) -> int:
    """Checks or updates each document; returns the exit status (the worst of them)."""
    documents = args.readme or list(DOCUMENTS)
    results = load_results(args.results)
    texts = {doc: doc.read_bytes().decode("utf-8") for doc in documents}
    quoted = {b.name for text in texts.values() for b in find_blocks(text)}
    for name in sorted(set(results) - quoted):
        print(f"not quoted: {args.results / name}.json")
    return max(_run_one(doc, texts[doc], results, args) for doc in documents)


def _run_one(document: Path, text: str, results: Mapping[str, Any], args: argparse.Namespace) -> int:
    """Checks or updates one document's blocks; returns its exit status."""
    check = check_readme(text, results)
    for name in check.missing:
        print(f"error: {document} block {name!r} quotes {args.results / name}.json, which does not exist")
    if args.check:
        for name in check.stale:
            print(f"stale: {document} block {name!r} differs from what {args.results / name}.json renders")
        if check.stale:
            print("re-render with: python -m benchmarks.report")
        elif not check.missing:
            print(f"{document}: all blocks match their results")
        return 0 if check.ok else 1
    if check.missing:
        return 1
    new_text, updated = update_readme(text, results)
    if new_text != text:
        document.write_bytes(new_text.encode("utf-8"))
    for name in updated:
        print(f"updated: block {name!r} from {args.results / name}.json")
    if not updated:
        print(f"{document}: all blocks up to date")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit status (0 fine, 1 stale or missing results, 2 bad input)."""
    args = _arguments(argv)
    try:
        return _run(args)
    except (ReportError, OSError, UnicodeDecodeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
