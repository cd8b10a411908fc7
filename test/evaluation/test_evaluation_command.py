"""cw-safety eval writes the report (keys nested as the issue lists them) and the pictures."""

from __future__ import annotations

import json

from ros_cw_safety.cli import main
from ros_cw_safety.evaluation import command
from test_evaluation_scorecard import make_truth, perfect_recording

REQUIRED = {
    'detection': ('precision', 'recall'),
    'mot': ('mota', 'motp_m', 'idf1', 'id_switches'),
    'identity': ('accuracy', 'time_to_first_correct_s_median'),
    'alerts': ('recall', 'precision', 'latency_p50_s', 'latency_p95_s',
               'false_danger_per_10min', 'fault_latency_s'),
    'activities': ('precision', 'recall'),
    'perf': ('revolutions', 'e2e_latency_p50_ms', 'e2e_latency_p99_ms',
             'cpu_ms_per_revolution'),
}


def _write_run(tmp_path) -> None:
    truth = make_truth(n_revs=80, dropout=(40, 50))
    with open(tmp_path / 'truth.jsonl', 'w') as f:
        for r in truth.revolutions + truth.events:
            f.write(json.dumps(r) + '\n')
    perfect_recording(truth).save(tmp_path / 'recording.jsonl')


def test_rescore_writes_report_json_markdown_and_pictures(tmp_path, capsys) -> None:
    _write_run(tmp_path)
    code = main(['eval', '--scenario', 'synthetic', '--out', str(tmp_path), '--rescore',
                 '--no-detection-zone'])
    assert code == 0
    report = json.loads((tmp_path / 'report.json').read_text())
    for section, keys in REQUIRED.items():
        for k in keys:
            assert k in report[section], f'{section}.{k}'
    assert report['mot']['mota'] == 1.0
    assert report['alerts']['fault_latency_s'] == 0.15
    assert report['perf']['cpu_ms_per_revolution']['total'] > 0
    md = (tmp_path / 'report.md').read_text()
    assert '| mota | 1.000 |' in md
    for name in ('birdseye.png', 'alerts_timeline.png'):
        assert (tmp_path / name).stat().st_size > 10_000
    out = capsys.readouterr().out
    assert 'MOTA 1.000' in out and 'report.md' in out


def test_rescore_of_an_empty_folder_is_one_clear_error(tmp_path, capsys) -> None:
    assert main(['eval', '--scenario', 'x', '--out', str(tmp_path), '--rescore']) == 2
    assert 'truth.jsonl does not exist' in capsys.readouterr().err


def test_summary_shows_dashes_for_capabilities_not_built() -> None:
    truth = make_truth(n_revs=10)
    rec = perfect_recording(truth)
    rec.nodes = []
    from ros_cw_safety.evaluation.scorecard import score

    lines = command.summary_lines(score(truth, rec))
    assert any(line.startswith('tracking    MOTA —') for line in lines)


def test_set_options_become_nested_node_parameters() -> None:
    got = command.parse_overrides(['tracker.association=nearest', 'tracker.gate.sigma=3.5',
                                   'geofence.alert.enter_revolutions=2'])
    assert got == {'tracker': {'association': 'nearest', 'gate': {'sigma': 3.5}},
                   'geofence': {'alert': {'enter_revolutions': 2}}}


def test_a_malformed_set_option_is_one_clear_error(tmp_path, capsys) -> None:
    assert main(['eval', '--scenario', 'x', '--out', str(tmp_path), '--set', 'tracker']) == 2
    assert 'NODE.PARAM=VALUE' in capsys.readouterr().err
