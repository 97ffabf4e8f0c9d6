"""Generated sections of a Markdown page, each between its own pair of HTML comment markers.

docs/validation.md is written by several commands: `gear-diagnostics report` writes the page,
and the false-alarm sweep, the run-up resonance check and the two-rig comparison each own one
section, marked ``<!-- <what>: written by <command> -->`` ... ``<!-- end of <what> -->``. A
command replaces its own section in place (or appends it); the page writer keeps every marked
section it finds, so that regenerating the page loses none of them.
"""

from __future__ import annotations

import re
from pathlib import Path

#: A generated section: its begin marker names the command that writes it.
_SECTION = re.compile(
    r'<!-- (?P<what>[^:>]+): written by [^>]*-->.*?<!-- end of (?:the )?(?P=what) -->', re.DOTALL)


def find_section(text: str, begin: str, end: str) -> str | None:
    """The section of ``text`` from ``begin`` to ``end`` (markers included), or None."""
    start = text.find(begin)
    stop = text.find(end, start + len(begin)) if start >= 0 else -1
    if start < 0 or stop < 0:
        return None
    return text[start:stop + len(end)]


def write_section(doc: str | Path, begin: str, end: str, lines: list[str]) -> Path:
    """Replace the section between ``begin`` and ``end`` of ``doc`` by ``lines`` (else append)."""
    path = Path(doc)
    text = path.read_text() if path.exists() else ''
    block = '\n'.join([begin, *lines, end])
    old = find_section(text, begin, end)
    text = text.replace(old, block) if old else text.rstrip('\n') + '\n\n' + block + '\n'
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def generated_sections(text: str) -> list[str]:
    """Every marked section of ``text`` (markers included), in page order."""
    return [m.group(0) for m in _SECTION.finditer(text)]
