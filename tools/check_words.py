"""Fail on words that speak of the project's own work instead of the product, and on machine paths.

A reader of this repository has no work sessions and no issue tracker: a run is named by what it is (a date, a
condition, a commit), and a claim is stated as a claim. A path of the machine something was written on means
nothing elsewhere: paths are repository-relative. This script reads every tracked text file (``git ls-files``;
binary files are skipped) and prints each offending line as ``path:line: text``; it exits 1 if there is one, 0
otherwise. ``make lint`` runs it (``python tools/check_words.py``, from anywhere in the repository).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

#: words about the project's own work: its sessions, its issues, the machine it ran on as "this VM"
WORDS = re.compile(
    r"\bsessions?[- ]?[0-9]"  # a work session by its number (one or a range, spaced or hyphenated)
    r"|\b(?:this|that|the) session(?:'s)?\b"  # "beside this session's tests", "killed with that session"
    r"|\bissue #?[0-9]"  # an issue by its number
    r"|\bthe issue(?:'s)\b|\bof the issue\b"  # an issue's target, a part of an issue
    r"|\bthis VM\b",
    re.IGNORECASE,
)
#: an absolute path of a machine (not part of a URL or of a relative path: nothing word-like just before it)
PATHS = re.compile(r"(?<![\w.~-])/(?:work|home|root|tmp)/")
#: legitimate temporary paths: (file, text on the line); each is a scratch folder a command makes or uses
ALLOWED = (
    ("benchmarks/engine_vs_torch.py", "/tmp/"),  # its scratch copy of the old tree, and its usage lines
    ("benchmarks/README.md", "/tmp/old"),  # the worktree command engine_vs_torch.py's usage shows
)
#: this file names the words it looks for
SELF = "tools/check_words.py"


def offending_lines(root: Path) -> list[str]:
    """``path:line: text`` for every line of a tracked text file under ``root`` with a word or path above."""
    names = subprocess.run(
        ["git", "ls-files", "-z"], cwd=root, check=True, capture_output=True, text=True
    ).stdout.split("\0")
    found = []
    for name in filter(None, names):
        path = root / name
        if name == SELF or not path.is_file():  # a tracked file deleted in the working tree: nothing to read
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:  # binary (images, gzip)
            continue
        for number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
            if WORDS.search(line) or (
                PATHS.search(line) and not any(name == file and text in line for file, text in ALLOWED)
            ):
                found.append(f"{name}:{number}: {line.strip()}")
    return found


def main() -> int:
    root = Path(
        subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], check=True, capture_output=True, text=True
        ).stdout.strip()
    )
    found = offending_lines(root)
    for line in found:
        print(line)
    if found:
        print(
            f"check_words: {len(found)} line(s) name a work session or issue, or hold an absolute machine path; "
            "name a run by its date, condition and commit, and use repository-relative paths",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
