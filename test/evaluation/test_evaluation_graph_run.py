"""A real eval run: the simulator and the node graph through the bring-up, over DDS, recorded."""

from __future__ import annotations

import json

from ros_cw_safety.cli import main


def test_eval_runs_the_graph_and_scores_what_the_built_nodes_produce(tmp_path, capsys) -> None:
    out = tmp_path / 'run'
    code = main(['eval', '--scenario', 'fixed_site', '--duration', '4', '--out', str(out),
                 '--no-detection-zone'])
    assert code == 0, capsys.readouterr().err
    report = json.loads((out / 'report.json').read_text())
    assert report['perf']['revolutions'] == 40
    ran = set(report['run']['nodes'])
    assert {'vlp16_driver', 'extraction'} <= ran
    assert report['run']['simulator']['revolutions'] == 40
    assert report['run']['mode'] == 'prerendered'
    assert report['run']['sender']['packets'] > 0
    # Every revolution the simulator sent came through the driver and the extraction (unless
    # the machine was too loaded for the simulator to keep real time: then it says so).
    if not report['run']['warnings']:
        assert report['perf']['revolutions_out']['extraction/candidates'] >= 36
    assert report['detection']['recall'] is not None
    assert report['perf']['cpu_ms_per_revolution']['extraction'] > 0.0
    truth = (out / 'truth.jsonl').read_text().splitlines()
    assert any('"sim_start"' in line for line in truth)
    for name in ('graph.yaml', 'graph.log', 'render.log', 'replay.log', 'recording.jsonl',
                 'report.md',
                 'birdseye.png', 'alerts_timeline.png'):
        assert (out / name).is_file(), name
