"""The repository reads as a product, not a log: no working history in tracked files, no dead links."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).parents[1]
# The word is spelled in two pieces so that this file does not hold it.
HISTORY_WORD = re.compile("sess" + "ion", re.IGNORECASE)


def _tracked_files() -> list[Path]:
    listing = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True
    ).stdout.decode()
    return [ROOT / name for name in listing.split("\0") if name]


def _is_binary(data: bytes) -> bool:
    return b"\0" in data[:8192]


def test_no_tracked_text_file_mentions_the_history_word():
    hits = []
    for path in _tracked_files():
        if not path.is_file():  # deleted in the working tree, not yet committed
            continue
        data = path.read_bytes()
        if _is_binary(data):
            continue
        for number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
            if HISTORY_WORD.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}")
    assert not hits, f"{len(hits)} lines name the history word: {', '.join(hits[:20])}"


def test_the_history_check_finds_the_word_in_any_case():
    word = "sess" + "ion"
    assert HISTORY_WORD.search(f"in {word.upper()} 3") and HISTORY_WORD.search(word.title())
    assert not _is_binary(word.encode()) and _is_binary(b"PNG\0\1")


def test_every_relative_link_of_the_readme_and_docs_points_to_a_tracked_file():
    tracked = {path.relative_to(ROOT).as_posix() for path in _tracked_files()}
    dead = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            resolved = (doc.parent / target).resolve().relative_to(ROOT.resolve()).as_posix()
            if resolved not in tracked:
                dead.append(f"{doc.name} -> {target}")
    assert not dead, f"links to files that are not tracked: {dead}"
