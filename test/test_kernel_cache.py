"""The numba cache follows every core source: a kernel never runs compiled against an old helper."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import snake_shape_ros
from snake_shape_ros.core import kernel_cache

PACKAGE = Path(snake_shape_ros.__file__).resolve().parent

# V of (19) at a fixed state: _cost_batch (cost.py) inlines model.fill_grounded_normal (V_s).
PROBE = """
import json, numpy as np, snake_shape_ros
from snake_shape_ros.core import KERNEL_CACHE_DIR, kernel_cache
warm = kernel_cache.is_warm()
from snake_shape_ros.core.cost import CostFunction, CostWeights
from snake_shape_ros.core.model import SnakeModel
model = SnakeModel(4, 0.1)
w, phi = np.zeros(3), np.array([0.3, -0.2, 0.4, 0.1])
theta = model.link_yaws(w, phi)
a, _ = model.constraint_matrices(w, phi)
cost = CostFunction(model, CostWeights(0.0, 0.0, 1.0, 0.8, 0.3), 1)
value, _ = cost.evaluate(phi[None], theta[None], model.link_centres(w, phi)[None], a[None],
                         np.ones((1, 4), bool))
print(json.dumps({'value': float(value[0]), 'cache': str(KERNEL_CACHE_DIR), 'warm': warm,
                  'package': snake_shape_ros.__file__}))
"""


def _probe(src: Path, cache: Path) -> dict:
    env = {**os.environ, 'PYTHONPATH': str(src), 'NUMBA_CACHE_DIR': str(cache)}
    done = subprocess.run(
        [sys.executable, '-c', PROBE], env=env, cwd=src, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_editing_a_helper_in_another_file_recompiles_the_caller(tmp_path):
    src = tmp_path / 'src'
    shutil.copytree(PACKAGE, src / 'snake_shape_ros', ignore=shutil.ignore_patterns('__pycache__'))
    cache = tmp_path / 'cache'
    first = _probe(src, cache)
    assert first['package'].startswith(str(src))  # the copy runs, not the installed tree
    assert not first['warm']
    again = _probe(src, cache)
    assert again['warm'] and again['cache'] == first['cache'] and again['value'] == first['value']

    # Edit the helper only (model.py), not the caller's file (cost.py): det(M) doubles, V_s halves.
    model_py = src / 'snake_shape_ros' / 'core' / 'model.py'
    text = model_py.read_text()
    old = 'det = normal[0, 0] * adj[0, 0] + normal[0, 1] * adj[1, 0] + normal[0, 2] * adj[2, 0]'
    assert old in text
    model_py.write_text(text.replace(old, f'det = 2.0 * ({old[6:]})', 1))
    edited = _probe(src, cache)
    assert edited['cache'] != first['cache']
    assert not edited['warm']
    assert abs(edited['value'] - first['value'] / 2.0) < 1e-9 * first['value']


def test_the_key_covers_every_core_source(tmp_path):
    core = tmp_path / 'core'
    shutil.copytree(PACKAGE / 'core', core, ignore=shutil.ignore_patterns('__pycache__'))
    before = kernel_cache.source_hash(core)
    assert before == kernel_cache.source_hash(PACKAGE / 'core')
    for path in sorted(core.glob('*.py')):
        text = path.read_text()
        path.write_text(text + '\n')
        assert kernel_cache.source_hash(core) != before, path.name
        path.write_text(text)
    assert kernel_cache.source_hash(core) == before


def test_load_kernels_says_when_it_compiles(monkeypatch, tmp_path):
    from snake_shape_ros.core import precompile

    lines = []
    monkeypatch.setattr(precompile, 'precompile', lambda: 12.5)
    monkeypatch.setattr(kernel_cache, 'cache_dir', lambda: tmp_path)
    assert precompile.load_kernels(lines.append) == (12.5, True)  # empty folder: a compile
    assert lines[0].startswith('compiling the numba kernels') and str(tmp_path) in lines[0]
    assert lines[1] == 'numba kernels compiled in 12.5 s'
    (tmp_path / 'x').mkdir()
    (tmp_path / 'x' / 'k.nbi').write_bytes(b'')
    lines.clear()
    assert precompile.load_kernels(lines.append) == (12.5, False)
    assert lines == ['numba kernels loaded from the cache in 12.5 s']
