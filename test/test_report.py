"""The results page and the README's headline table: generated from doc/results/ and equal to it."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from snake_shape_ros.tools import report

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / report.RESULTS_DIR
LIMIT_BYTES = 2 * 2**20


def _copy_tree(tmp_path: Path) -> Path:
    """A root with the README, doc/results.md and doc/results/ of the checkout."""
    root = tmp_path / 'root'
    shutil.copytree(RESULTS, root / report.RESULTS_DIR)
    shutil.copy(ROOT / report.PAGE, root / report.PAGE)
    shutil.copy(ROOT / report.README, root / report.README)
    return root


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, '-m', 'snake_shape_ros.tools.report', *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )


def _committed(path: Path) -> bytes:
    return (ROOT / path).read_bytes()


def test_the_committed_page_and_readme_block_are_the_ones_the_artifacts_make(tmp_path):
    root = _copy_tree(tmp_path)
    (root / report.PAGE).unlink()  # made again from nothing but the artifacts
    done = _run('--root', str(root))
    assert done.returncode == 0, done.stderr
    assert (root / report.PAGE).read_bytes() == _committed(report.PAGE), 'run make report and commit'
    assert (root / report.README).read_bytes() == _committed(report.README), 'run make report and commit'
    assert 'not cited' not in done.stderr


def test_make_report_on_the_checkout_changes_nothing_and_twice_the_same(tmp_path):
    if shutil.which('make') is None:
        pytest.skip('make is not installed')
    root = _copy_tree(tmp_path)
    for _ in range(2):
        done = subprocess.run(
            ['make', '-s', 'report', f'REPORT_ARGS=--root {root}'],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, done.stdout + done.stderr
        assert (root / report.PAGE).read_bytes() == _committed(report.PAGE)
        assert (root / report.README).read_bytes() == _committed(report.README)


def test_check_passes_on_the_checkout_and_fails_when_an_artifact_changes(tmp_path):
    assert _run('--check').returncode == 0
    root = _copy_tree(tmp_path)
    path = root / report.RESULTS_DIR / 'benchmark_seed0_summary.json'
    data = json.loads(path.read_text(encoding='utf-8'))
    changed = data['acceptance']['accepted'] - 1  # one fewer than the artifact says
    data['acceptance']['accepted'] = changed
    path.write_text(json.dumps(data), encoding='utf-8')
    done = _run('--root', str(root), '--check')
    assert done.returncode == 1
    assert 'results.md differs' in done.stderr and 'README.md differs' in done.stderr
    assert _run('--root', str(root)).returncode == 0
    page = (root / report.PAGE).read_text(encoding='utf-8')
    assert f'| outcome | {changed}/{data["trials"]} accepted |' in page


def test_every_file_in_doc_results_is_cited_and_the_folder_is_at_most_2_mb():
    _, _, uncited = report.build(ROOT)
    assert uncited == []
    size = sum(p.stat().st_size for p in RESULTS.iterdir() if p.is_file())
    assert size <= LIMIT_BYTES, f'doc/results/ holds {size} bytes'


def test_every_artifact_names_its_command_commit_and_says_whether_the_machine_was_recorded():
    _, sections = report.load_manifest(RESULTS)
    for section in sections:
        for artifact in section.artifacts:
            block = artifact.provenance
            assert block.get('command'), artifact.file
            assert re.fullmatch(r'[0-9a-f]{40}', block.get('commit') or ''), artifact.file
            assert isinstance(block.get('recorded'), bool), artifact.file
            if block['recorded']:
                assert block['machine']['cores'] >= 1, artifact.file


def test_every_link_of_the_page_resolves_and_every_headline_row_links_a_heading():
    page = _committed(report.PAGE).decode('utf-8')
    targets = re.findall(r'\]\((results/[^)]+)\)', page)
    assert targets
    for target in targets:
        assert (ROOT / 'doc' / target).is_file(), target
    anchors = {report.slug(h) for h in re.findall(r'^## (.+)$', page, flags=re.M)}
    readme = _committed(report.README).decode('utf-8')
    block = readme[readme.index(report.BEGIN) : readme.index(report.END)]
    rows = re.findall(r'\]\(doc/results\.md#([^)]+)\)', block)
    assert 1 <= len(rows) <= report.MAX_HEADLINES
    assert set(rows) <= anchors


def test_the_page_speaks_of_no_development_history():
    page = _committed(report.PAGE).decode('utf-8').lower()
    for phrase in ('issue', 'stop before', 'this stop', 'before the', 'final code'):
        assert phrase not in page, phrase


def _add_section(root: Path, entry: dict, artifact: str, data: dict) -> None:
    (root / report.RESULTS_DIR / artifact).write_text(json.dumps(data), encoding='utf-8')
    manifest_path = root / report.RESULTS_DIR / report.MANIFEST
    manifest = yaml.safe_load(manifest_path.read_text(encoding='utf-8'))
    manifest['sections'].append(entry)
    manifest_path.write_text(yaml.safe_dump(manifest, allow_unicode=True), encoding='utf-8')


def test_a_manifest_entry_adds_a_section_with_its_optional_fields(tmp_path):
    root = _copy_tree(tmp_path)
    matrix = json.loads((RESULTS / 'robustness_paper_body_fig5.json').read_text(encoding='utf-8'))
    matrix['rows'] = [dict(matrix['rows'][0], meets_targets=True)]  # one run within the targets: 1/1
    for k, row in enumerate(matrix['rows']):
        row.update(mode_fidelity=0.5 + 0.01 * k, pitch_torque_peak_nm=2.0 + k, accepted=k != 0)
    _add_section(
        root,
        {
            'title': 'Robustness on a new body',
            'renderer': 'robustness',
            'artifacts': ['robustness_new_body.json'],
            'headline': None,
        },
        'robustness_new_body.json',
        matrix,
    )
    summary = json.loads((RESULTS / 'benchmark_seed0_summary.json').read_text(encoding='utf-8'))
    summary['acceptance'] = {
        'accepted': 498,
        'trials': 500,
        'guarantees': {'head': {'accepted': 499, 'trials': 500}, 'final_shape': 498},
    }
    _add_section(
        root,
        {
            'title': 'Acceptance per guarantee',
            'renderer': 'benchmark',
            'artifacts': ['benchmark_acceptance.json'],
            'headline': 'Acceptance',
        },
        'benchmark_acceptance.json',
        summary,
    )
    done = _run('--root', str(root))
    assert done.returncode == 0, done.stderr
    page = (root / report.PAGE).read_text(encoding='utf-8')
    assert '## Robustness on a new body' in page and '## Acceptance per guarantee' in page
    assert '| mode fidelity | pitch torque peak [N m] | accepted |' in page
    first = matrix['rows'][0]
    assert f'| {first["condition"]} | {first["pair"]} | 1/1 |' in page
    assert '| 0.5 | 2 | 0/1 |' in page  # the first row's optional figures
    assert '| accepted (every guarantee) | 498/500 |' in page
    assert '| accepted: final_shape | 498 |' in page and '| accepted: head | 499/500 |' in page
    readme = (root / report.README).read_text(encoding='utf-8')
    assert '[Acceptance](doc/results.md#acceptance-per-guarantee) | 498/500 accepted' in readme
    # The new files are cited: nothing is reported uncited.
    assert 'not cited' not in done.stderr


def test_an_uncited_file_fails_the_check(tmp_path):
    root = _copy_tree(tmp_path)
    (root / report.RESULTS_DIR / 'stray.json').write_text('{}', encoding='utf-8')
    done = _run('--root', str(root), '--check')
    assert done.returncode == 1 and 'stray.json is not cited' in done.stderr


def test_a_readme_without_the_markers_is_an_error_that_says_so(tmp_path):
    root = _copy_tree(tmp_path)
    (root / report.README).write_text('# snake_shape_ros\n', encoding='utf-8')
    done = _run('--root', str(root))
    assert done.returncode == 2
    assert report.BEGIN in done.stderr and report.END in done.stderr
    assert (root / report.PAGE).read_bytes() == _committed(report.PAGE)  # nothing written


def test_more_headline_rows_than_the_readme_takes_is_an_error(tmp_path):
    root = _copy_tree(tmp_path)
    path = root / report.RESULTS_DIR / report.MANIFEST
    manifest = yaml.safe_load(path.read_text(encoding='utf-8'))
    for k, section in enumerate(manifest['sections']):
        section['headline'] = f'row {k}'
    assert len(manifest['sections']) > report.MAX_HEADLINES
    path.write_text(yaml.safe_dump(manifest, allow_unicode=True), encoding='utf-8')
    done = _run('--root', str(root))
    assert done.returncode == 2 and f'more than {report.MAX_HEADLINES} headline rows' in done.stderr


def test_an_artifact_without_a_command_is_an_error(tmp_path):
    root = _copy_tree(tmp_path)
    path = root / report.RESULTS_DIR / 'host_noise_n8.json'
    data = json.loads(path.read_text(encoding='utf-8'))
    del data['provenance']
    path.write_text(json.dumps(data), encoding='utf-8')
    done = _run('--root', str(root))
    assert done.returncode == 2 and 'host_noise_n8.json: no provenance.command' in done.stderr


def test_numbers_keep_their_significant_digits_without_an_exponent():
    assert report.num(124.3, '.2g') == '124'
    assert report.num(0.0098, '.2g') == '0.0098'
    assert report.num(2.0, '.3g') == '2'
    assert report.num(0.04, '.3f', unit='rad/s') == '0.040 rad/s'
    assert report.num(float('nan')) == report.MISSING and report.num(None) == report.MISSING
    assert report.slug("The paper's Fig. 5 case, kinematic") == 'the-papers-fig-5-case-kinematic'


def test_a_headline_names_the_oldest_artifact_by_its_time_of_day_too():
    def artifact(name, date, commit):
        return report.Artifact(name, {'provenance': {'date': date, 'commit': commit}})

    section = report.Section(
        'Robustness',
        'robustness',
        [
            artifact('later.json', '2026-12-25T07:36:34+00:00', '3c67a2d0'),
            artifact('earlier.json', '2026-12-25T05:36:17+00:00', '958486a0'),
        ],
    )
    assert report.measured_on(section) == '2026-12-25, `958486a`'
