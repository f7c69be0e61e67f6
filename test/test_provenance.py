"""The provenance block: command line, commit, machine; and the block made from git history."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from snake_shape_ros.tools import provenance

ROOT = Path(__file__).resolve().parents[1]


def _git(*args: str) -> str:
    return subprocess.run(('git', *args), cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def test_the_command_line_quotes_what_a_shell_would_split():
    line = provenance.command_line('snake_shape_ros.apps.benchmark', ['--out', 'a b.json', '--jobs', 2])
    assert line == "python -m snake_shape_ros.apps.benchmark --out 'a b.json' --jobs 2"


def test_collect_names_the_checkout_commit_and_this_machine():
    block = provenance.collect('snake_shape_ros.tools.host_noise', ['--repeats', '5'])
    assert block['commit'] == _git('rev-parse', 'HEAD')
    assert block['dirty'] == bool(
        _git('status', '--porcelain', '--untracked-files=no', '--', *provenance.CODE_PATHS)
    )
    assert block['command'] == 'python -m snake_shape_ros.tools.host_noise --repeats 5'
    assert block['machine']['cores'] >= 1 and block['machine']['hostname']
    assert len(block['load_average_start']) == 3 and len(block['load_average']) == 3
    assert block['recorded'] is True
    json.dumps(block)  # JSON-ready


def test_a_tool_run_with_python_m_names_its_own_module():
    # __spec__.name is the module's dotted name also when it runs as __main__.
    code = 'import sys; sys.argv = ["x", "--flag"]; ' + (
        'from snake_shape_ros.tools import provenance; '
        'import snake_shape_ros.tools.host_noise as m; print(provenance.collect(m.__spec__.name)["command"])'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == 'python -m snake_shape_ros.tools.host_noise --flag'


def _repository(tmp_path: Path, files: dict) -> Path:
    """A git repository with ``files`` (path: text) committed."""
    repo = tmp_path / 'repo'
    repo.mkdir()
    for args in (('init', '-q'), ('config', 'user.email', 'a@b'), ('config', 'user.name', 'a')):
        subprocess.run(('git', *args), cwd=repo, check=True)
    for name, text in files.items():
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        (repo / name).write_text(text, encoding='utf-8')
    subprocess.run(('git', 'add', '.'), cwd=repo, check=True)
    subprocess.run(('git', 'commit', '-qm', 'add'), cwd=repo, check=True)
    return repo


def test_dirty_means_changed_code_not_changed_results_or_docs(tmp_path):
    repo = _repository(tmp_path, {'a.py': 'x = 1\n', 'doc/results/r.json': '{}', 'README.md': '# r\n'})
    assert provenance.collect('m', [], repository=repo)['dirty'] is False
    (repo / 'doc/results/r.json').write_text('{"a": 1}', encoding='utf-8')
    (repo / 'README.md').write_text('# r2\n', encoding='utf-8')
    assert provenance.collect('m', [], repository=repo)['dirty'] is False
    (repo / 'a.py').write_text('x = 2\n', encoding='utf-8')
    assert provenance.collect('m', [], repository=repo)['dirty'] is True


def test_the_block_from_history_names_the_commit_that_added_the_file(tmp_path):
    repo = _repository(tmp_path, {'r.json': '{}'})
    added = subprocess.run(
        ('git', 'log', '--diff-filter=A', '--format=%H', '-1', '--', 'r.json'),
        cwd=repo,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    block = provenance.from_history(repo / 'r.json', command='python -m x')
    assert block['commit'] == added
    assert block['recorded'] is False and block['machine'] is None
    assert block['command'] == 'python -m x'


@pytest.mark.parametrize(
    ('module', 'args'),
    [
        (
            'snake_shape_ros.apps.simulate',
            ['--initial', 'fig5_initial', '--target', 'fig5_target', '--quiet'],
        ),
        ('snake_shape_ros.tools.host_noise', ['--repeats', '3']),
        ('snake_shape_ros.apps.benchmark', ['--only', '3', '--jobs', '1']),  # an accepted trial: exit 0
    ],
)
def test_a_tool_writes_its_command_and_this_checkout_into_its_artifact(tmp_path, module, args):
    out = tmp_path / 'artifact.json'
    option = '--summary' if module.endswith('simulate') else '--out'
    done = subprocess.run(
        [sys.executable, '-m', module, *args, option, str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    block = json.loads(out.read_text(encoding='utf-8'))['provenance']
    assert block['command'] == provenance.command_line(module, [*args, option, str(out)])
    assert block['commit'] == _git('rev-parse', 'HEAD')
    assert block['recorded'] is True
