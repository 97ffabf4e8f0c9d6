"""Generated sections of docs/validation.md: each command replaces its own, the page writer keeps
every one (the false-alarm table, the run-up resonances and the two-rig comparison)."""

from __future__ import annotations

from pathlib import Path

from gear_twin_validation.calibrate_rigs import RIGS_BEGIN, RIGS_END
from gear_twin_validation.doc_sections import generated_sections, write_section
from gear_twin_validation.report import FALSE_ALARM_BEGIN, FALSE_ALARM_END
from gear_twin_validation.runup_frf import SECTION_BEGIN, SECTION_END

MARKERS = [(FALSE_ALARM_BEGIN, FALSE_ALARM_END), (SECTION_BEGIN, SECTION_END),
           (RIGS_BEGIN, RIGS_END)]


def test_a_section_is_appended_once_then_replaced_in_place(tmp_path: Path) -> None:
    doc = tmp_path / 'page.md'
    doc.write_text('# Page\n\nintro\n')
    for number, (begin, end) in enumerate(MARKERS):
        write_section(doc, begin, end, [f'first {number}'])
    write_section(doc, SECTION_BEGIN, SECTION_END, ['second'])
    text = doc.read_text()
    assert text.startswith('# Page\n\nintro\n')
    assert text.count(SECTION_BEGIN) == 1 and 'first 1' not in text and 'second' in text
    # the replaced section keeps its place between the other two
    assert text.index(FALSE_ALARM_END) < text.index('second') < text.index(RIGS_BEGIN)


def test_every_marked_section_is_found_in_page_order_and_nothing_else(tmp_path: Path) -> None:
    doc = tmp_path / 'page.md'
    doc.write_text('# Page\n\n<!-- a comment that is not a section -->\n')
    for number, (begin, end) in enumerate(MARKERS):
        write_section(doc, begin, end, ['', f'| row | {number} |', ''])
    found = generated_sections(doc.read_text())
    assert [s.splitlines()[0] for s in found] == [b for b, _ in MARKERS]
    assert [s.splitlines()[-1] for s in found] == [e for _, e in MARKERS]
    assert all(f'| row | {n} |' in s for n, s in enumerate(found))
