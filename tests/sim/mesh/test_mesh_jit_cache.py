"""Numba caches of the simulator are dropped when any jitted source changes (mesh/jit_cache)."""

from __future__ import annotations

from pathlib import Path

from gear_twin_sim.mesh.jit_cache import invalidate_stale_caches


def _package(root: Path) -> tuple[Path, Path]:
    for name in ('mesh', 'dynamics'):
        (root / name / '__pycache__').mkdir(parents=True)
        (root / name / 'module.py').write_text(f'# {name}\n')
    return root / 'mesh' / '__pycache__', root / 'dynamics' / '__pycache__'


def test_a_changed_callee_source_drops_the_cached_callers_of_both_packages(tmp_path: Path) -> None:
    mesh_cache, dynamics_cache = _package(tmp_path)
    assert invalidate_stale_caches(tmp_path)  # no fingerprint yet: start clean
    for cache in (mesh_cache, dynamics_cache):
        (cache / 'f-1.py311.nbi').write_text('index')
        (cache / 'f-1.py311.1.nbc').write_text('code')
        (cache / 'module.cpython-311.pyc').write_text('bytecode')
    assert not invalidate_stale_caches(tmp_path)  # sources unchanged: caches kept
    assert (dynamics_cache / 'f-1.py311.nbi').exists()
    # a callee in mesh/ changes: the cached caller in dynamics/ embeds the old callee code
    (tmp_path / 'mesh' / 'module.py').write_text('# mesh, edited\n')
    assert invalidate_stale_caches(tmp_path)
    for cache in (mesh_cache, dynamics_cache):
        assert not list(cache.glob('*.nbi')) and not list(cache.glob('*.nbc'))
        assert (cache / 'module.cpython-311.pyc').exists()  # Python's own cache untouched
    assert not invalidate_stale_caches(tmp_path)
