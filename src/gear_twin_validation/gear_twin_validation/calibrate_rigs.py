"""The paper's claims on two rigs side by side: the section "Two rigs side by side" of a document.

    python -m gear_twin_validation.calibrate_rigs OUT_A OUT_B [--doc docs/validation.md]

OUT_A and OUT_B are the ``--out`` folders of two ``gear-diagnostics paper`` runs (e.g. the
packaged rig and ``--config fzg_rig_paper_emulation``, docs/calibration.md). The section lies
between RIGS_BEGIN and RIGS_END (``doc_sections``): it is replaced in place, or appended, and
``gear-diagnostics report`` keeps it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from gear_twin_validation.errors import ValidationError

RIGS_BEGIN = '<!-- two rigs: written by python -m gear_twin_validation.calibrate_rigs -->'
RIGS_END = '<!-- end of the two rigs -->'


def _range(values: list[float], digits: int = 3) -> str:
    lo, hi = min(values), max(values)
    return f'{lo:.{digits}g}' if f'{lo:.{digits}g}' == f'{hi:.{digits}g}' \
        else f'{lo:.{digits}g} .. {hi:.{digits}g}'


def claim_figures(result: dict[str, Any]) -> dict[str, str]:
    """One short figure per claim of a ``paper.json`` object."""
    c = result['claims']
    h5 = c['h5_significant']['figure']
    records = [e[p] for e in h5.values() for p in ('healthy', 'pitted')]
    above = sum(1 for r in records if r['h5_above_h4_and_h6'])
    qs = [e['quasi_static_h5_over_h1'] for e in h5.values()]
    mode = c['mode_near_5fm']['figure']
    near = mode['modes_within_5_percent']
    best = max(near, key=lambda m: m['mesh_strain_energy_share']) if near else None
    pitted = [v['count'] for st in c['sidebands_pitted']['figure'].values() for v in st.values()]
    short = sorted({(s, i) for s, st in c['sidebands_pitted']['figure'].items()
                    for i, v in st.items() if v['count'] != 15})
    healthy = [v['count'] for st in c['sidebands_healthy']['figure'].values() for v in st.values()]
    asym = c['sideband_asymmetry']['figure']
    ratios = {i: [st[i]['lower_over_upper'] for st in asym.values()
                  if st[i]['lower_over_upper'] is not None] for i in ('4-5', '5-6')}
    esd = c['esd_higher_with_pit']['figure']
    trend = c['esd_rises_with_load']['figure']['spearman_vs_stage']
    peaks = c['esd_peaks_higher_with_pit']['figure']
    missing = ''
    if short:
        stages = sorted({int(s) for s, _ in short})
        missing = (f"; not 15 in {', '.join(sorted({i for _, i in short}))} at stages "
                   f"{', '.join(str(s) for s in stages)}")
    return {
        'h5_significant': (f'H5 above H4 and H6 in {above} of {len(records)} records; H5/H1 '
                           f"{_range([r['h5_over_h1'] for r in records])} vs quasi-static "
                           f'{_range(qs)}'),
        'mode_near_5fm': (f"{best['frequency_hz']:.0f} Hz, share "
                          f"{best['mesh_strain_energy_share']:.3f}" if best
                          else 'no mode within +-5 %') +
                         f" (best share {mode['best_mesh_share_within_5_percent']:.3f})",
        'sidebands_pitted': f'counts {_range(pitted)}{missing}',
        'sidebands_healthy': f'counts {_range(healthy)}',
        'sideband_asymmetry': (f"lower/upper 4-5: {_range(ratios['4-5'])}, 5-6: "
                               f"{_range(ratios['5-6'])}"),
        'esd_higher_with_pit': (f"{esd['stages_higher']} of {esd['of']}; pitted/healthy "
                                f"{_range(list(esd['ratio_pitted_over_healthy'].values()))}"),
        'esd_rises_with_load': (f"Spearman healthy {trend['healthy']:.2f}, pitted "
                                f"{trend['pitted']:.2f}"),
        'esd_peaks_higher_with_pit': f"{peaks['stages_higher']} of {peaks['of']}",
    }


def section(a: dict[str, Any], b: dict[str, Any], a_dir: str, b_dir: str) -> list[str]:
    """The Markdown lines of the section (without its markers) of two paper results."""
    fa, fb = claim_figures(a), claim_figures(b)
    name_a, name_b = a.get('rig_file', 'fzg_rig'), b.get('rig_file', 'fzg_rig')

    def holds(result: dict[str, Any], claim: str) -> str:
        return '**yes**' if result['claims'][claim]['holds'] else '**no**'

    lines = ['', '## Two rigs side by side', '',
             f'The paper\'s claims on the packaged rig `{name_a}` and on `{name_b}`, the rig made '
             'to reproduce the paper\'s 2400 Hz mode at the price of non-physical seats and '
             'bearings (docs/calibration.md, "The paper-emulation rig"). Same runs as above '
             '(30 Hz, stages 4..10, healthy and the paper pit, 30 revolutions against a healthy '
             'baseline); regenerate with',
             '', '```sh',
             f'.venv/bin/gear-diagnostics paper --no-sensitivity --out {a_dir}',
             f'.venv/bin/gear-diagnostics paper --no-sensitivity --config {name_b} --out {b_dir}',
             f'.venv/bin/python -m gear_twin_validation.calibrate_rigs {a_dir} {b_dir}',
             '```', '',
             f'Code versions `{a.get("code_version")}` and `{b.get("code_version")}`.', '',
             f'| claim | `{name_a}` | holds | `{name_b}` | holds |',
             '|---|---|---|---|---|']
    for claim in a['claims']:
        if claim in b['claims']:
            lines.append(f'| `{claim}` | {fa[claim]} | {holds(a, claim)} | {fb[claim]} | '
                         f'{holds(b, claim)} |')
    lines.append('')
    return lines


def write_section(a_dir: str | Path, b_dir: str | Path, doc: str | Path) -> Path:
    """Write (or replace) the section in ``doc`` from two paper run folders.

    Raises:
        ValidationError: a ``paper.json`` is missing.
    """
    results = []
    for folder in (a_dir, b_dir):
        path = Path(folder) / 'paper.json'
        if not path.exists():
            raise ValidationError(f'{path} not found: run `gear-diagnostics paper --out '
                                  f'{folder}` first')
        results.append(json.loads(path.read_text()))
    from gear_twin_validation.doc_sections import write_section as write_marked

    return write_marked(doc, RIGS_BEGIN, RIGS_END,
                        section(results[0], results[1], str(a_dir), str(b_dir)))


def main(argv: list[str] | None = None) -> int:
    """Command line: write the section; errors print one line and exit 2."""
    parser = argparse.ArgumentParser(prog='python -m gear_twin_validation.calibrate_rigs')
    parser.add_argument('out_a', help='paper run folder of the first rig')
    parser.add_argument('out_b', help='paper run folder of the second rig')
    parser.add_argument('--doc', default='docs/validation.md')
    args = parser.parse_args(argv)
    try:
        path = write_section(args.out_a, args.out_b, args.doc)
    except (ValidationError, OSError, KeyError, ValueError) as exc:
        print(f'calibrate_rigs: error: {exc}', file=sys.stderr)
        return 2
    print(f'wrote the two-rig section of {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
