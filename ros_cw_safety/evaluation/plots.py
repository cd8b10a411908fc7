"""
Pictures of an eval run (matplotlib, Agg backend: no display needed).

- :func:`plot_birdseye`: ground-truth worker paths against the tracks, labelled with the
  identities identity fusion gave them, in ``odom``;
- :func:`plot_alert_timeline`: ground-truth occupancy of the motion area per worker against the
  alert stream's overall level and the per-agent DANGER statuses;
- :func:`plot_detection_zone`: the ISO 16001-style detection-zone map (polar grid, one marker
  per test-body position), from :mod:`ros_cw_safety.evaluation.detection_zone`'s result.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 - the backend is chosen first
import numpy as np  # noqa: E402
from ros_cw_safety import contract as c  # noqa: E402
from ros_cw_safety.evaluation import detection_zone as dz  # noqa: E402
from ros_cw_safety.evaluation import scorecard as sc  # noqa: E402

_LEVEL_Y = {c.ALERT_CLEAR: 0, c.ALERT_CAUTION: 1, c.ALERT_DANGER: 2, c.ALERT_FAULT: 3}
_LEVEL_COLOUR = {c.ALERT_CLEAR: 'tab:green', c.ALERT_CAUTION: 'gold',
                 c.ALERT_DANGER: 'tab:red', c.ALERT_FAULT: 'tab:purple'}


def _gt(truth: sc.Truth, rec: sc.Recording) -> sc._GroundTruth:
    return sc._GroundTruth(truth, sc._origin_index(truth, rec))


def plot_birdseye(truth: sc.Truth, rec: sc.Recording, path: str | Path,
                  title: str = '') -> Path:
    """Ground-truth paths (lines) vs tracks (dots, one colour per track id) in ``odom``."""
    gt = _gt(truth, rec)
    fig, ax = plt.subplots(figsize=(9, 9))
    paths: dict[str, list] = {}
    names: dict[str, str] = {}
    for i in range(len(truth.revolutions)):
        for o, p in zip(gt.workers[i], gt.odom_xy[i], strict=True):
            paths.setdefault(o['object_id'], []).append(p)
            names[o['object_id']] = str(o.get('worker_id') or 'untagged')
    for oid, pts in paths.items():
        a = np.array(pts)
        ax.plot(a[:, 0], a[:, 1], '-', color='0.35', lw=2.5, alpha=0.5, zorder=1)
        tag = oid if names[oid] == oid else f'{oid} ({names[oid]})'
        ax.annotate(tag, a[0], fontsize=8, color='0.2')
        ax.plot(*a[-1], 'k>', ms=6, zorder=2)
    topic = sc.T_IDENTIFIED if rec.topic(sc.T_IDENTIFIED) else sc.T_TRACKS
    tracks: dict[int, list] = {}
    label: dict[int, str] = {}
    for m in rec.topic(topic):
        for d in sc._worker_tracks(m):
            tid = int(sc._f(d, 'id'))
            tracks.setdefault(tid, []).append((sc._f(d, 'x_m'), sc._f(d, 'y_m')))
            if d.get('identity') == c.IDENTITY_MATCHED and d.get('worker_id'):
                label[tid] = str(d.get('worker_name') or d['worker_id'])
    cmap = plt.get_cmap('tab20')
    for k, (tid, pts) in enumerate(sorted(tracks.items())):
        a = np.array(pts)
        ax.scatter(a[:, 0], a[:, 1], s=4, color=cmap(k % 20), zorder=3)
        ax.annotate(f'#{tid} {label.get(tid, "")}'.strip(), a[-1], fontsize=8,
                    color=cmap(k % 20), zorder=4)
    _draw_zones(ax, truth, rec, gt)
    o = sc.site_to_odom(np.array([[gt.origin_pose.get('x', 0.0), gt.origin_pose.get('y', 0.0),
                                   gt.origin_pose.get('z', 0.0)]]), gt.origin_pose)[0]
    ax.plot(o[0], o[1], 'b^', ms=10, label='sensor (first revolution)')
    ax.plot([], [], '-', color='0.35', lw=2.5, alpha=0.5, label='ground truth')
    ax.scatter([], [], s=8, color=cmap(0), label='tracks (#id name)')
    ax.set_aspect('equal')
    ax.grid(True, alpha=0.3)
    ax.set_xlabel('x, odom [m]')
    ax.set_ylabel('y, odom [m]')
    ax.set_title(title or 'ground truth vs tracks')
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


_ZONE_COLOUR = {'outdoor': 'tab:green', 'semi_outdoor': 'tab:red',
                'semi_underground': 'tab:brown', 'underground': 'tab:purple'}


def _draw_zones(ax: Any, truth: sc.Truth, rec: sc.Recording, gt: sc._GroundTruth) -> None:
    """The geofence's last published zones (odom) and the true motion area at the start."""
    from shapely import wkt
    from shapely.errors import ShapelyError

    last = next((m for m in reversed(rec.topic('zones')) if m.items), None)
    for d in (last.items if last else []):
        try:
            geom = wkt.loads(str(d.get('wkt', '')))
        except (ShapelyError, ValueError):
            continue
        for poly in getattr(geom, 'geoms', [geom]):
            if poly.geom_type != 'Polygon':
                continue
            x, y = poly.exterior.xy
            colour = _ZONE_COLOUR.get(str(d.get('category')), '0.5')
            ax.fill(x, y, color=colour, alpha=0.08, zorder=0)
            ax.plot(x, y, '-', color=colour, lw=1, alpha=0.6, zorder=0)
            ax.annotate(str(d.get('name', '')), (x[0], y[0]), fontsize=7, color=colour)
    m = truth.revolutions[0].get('machine')
    if m and m.get('motion_area_radius_m'):
        c = m.get('swing_center', m)
        a = np.linspace(0, 2 * np.pi, 90)
        r = float(m['motion_area_radius_m'])
        ring = np.c_[c['x'] + r * np.cos(a), c['y'] + r * np.sin(a), np.zeros_like(a)]
        p = sc.site_to_odom(ring, gt.origin_pose)
        ax.plot(p[:, 0], p[:, 1], '--', color='tab:red', lw=1, alpha=0.7,
                label='true motion area (start)')


def plot_alert_timeline(truth: sc.Truth, rec: sc.Recording, path: str | Path,
                        title: str = '') -> Path:
    """Motion-area occupancy per worker (truth) above the alert level over time (graph)."""
    t0 = int(truth.stamps[0])
    period_s = truth.period_ns / 1e9
    workers = sorted({o['object_id'] for r in truth.revolutions for o in r['objects']
                      if o.get('class') == 'worker'})
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 2.5 + 0.35 * len(workers)),
                                   sharex=True,
                                   gridspec_kw={'height_ratios': [max(1, len(workers)), 2]})
    for k, oid in enumerate(workers):
        spans = [((int(r['stamp_ns']) - t0) / 1e9, period_s) for r in truth.revolutions
                 for o in r['objects'] if o['object_id'] == oid and o.get('in_motion_area')]
        ax1.broken_barh(spans, (k - 0.4, 0.8), color='tab:red', alpha=0.6, linewidth=0)
    for s, e in ((e['start_ns'], e['end_ns']) for e in truth.events_of('lidar_dropout')):
        for ax in (ax1, ax2):
            ax.axvspan((s - t0) / 1e9, (e - t0) / 1e9, color='tab:purple', alpha=0.15)
    ax1.set_yticks(range(len(workers)))
    ax1.set_yticklabels(workers, fontsize=8)
    ax1.set_ylim(-0.6, len(workers) - 0.4)
    ax1.set_title(title or 'ground truth: in the motion area (red); sensor dropout (purple)')
    msgs = sorted(rec.topic(sc.T_ALERTS), key=lambda m: m.recv_ns)
    ts, ys, cs = [], [], []
    agent_t, agent_y = [], []
    for m in msgs:
        overall, agents = sc._alert_items(m)
        if overall is None:
            continue
        lvl = sc._overall_level(m) or c.ALERT_CLEAR
        ts.append((m.recv_ns - t0) / 1e9)
        ys.append(_LEVEL_Y.get(lvl, 0))
        cs.append(_LEVEL_COLOUR.get(lvl, 'k'))
        for a in agents:
            if a.get('level') == c.ALERT_DANGER:
                agent_t.append((m.stamp_ns - t0) / 1e9)
                agent_y.append(2.25)
    if ts:
        ax2.step(ts, ys, where='post', color='0.5', lw=1)
        ax2.scatter(ts, ys, c=cs, s=6, zorder=3)
    if agent_t:
        ax2.scatter(agent_t, agent_y, marker='|', color='tab:red', s=30,
                    label='agent DANGER (by revolution stamp)')
        ax2.legend(loc='upper right', fontsize=8)
    ax2.set_yticks(list(_LEVEL_Y.values()))
    ax2.set_yticklabels(list(_LEVEL_Y.keys()), fontsize=8)
    ax2.set_ylim(-0.5, 3.5)
    # The graph reports (FAULT: no sensor yet) before the first revolution; show the run only.
    t_end = (int(truth.stamps[-1]) - t0) / 1e9 + period_s
    ax2.set_xlim(-1.0, t_end + 1.0)
    ax2.set_xlabel('time since the first revolution [s]')
    ax2.set_title('alerts: overall level (by receive time)', fontsize=10)
    for ax in (ax1, ax2):
        ax.grid(True, axis='x', alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _status_from_rate(r: dict[str, Any], rate: np.ndarray, need: float) -> np.ndarray:
    # Results without a status: detected / sometimes by rate, never by the 5-point cut.
    pts = np.asarray([[np.nan if v is None else v for v in row]
                      for row in r.get('points') or []], dtype=float)
    if pts.shape != rate.shape:
        pts = np.full(rate.shape, np.inf)
    out = np.full(rate.shape, None, dtype=object)
    out[rate >= need] = dz.DETECTED
    out[(rate > 0) & (rate < need)] = dz.PARTIAL
    out[(rate == 0) & (pts >= dz.UNSEEN_POINTS)] = dz.MISSED
    out[(rate == 0) & (pts < dz.UNSEEN_POINTS)] = dz.BLIND
    return out


def plot_detection_zone(result: dict[str, Any], path: str | Path, title: str = '') -> Path:
    """
    ISO 16001-style detection-zone map on a polar grid.

    ``result`` as :func:`ros_cw_safety.evaluation.detection_zone.detection_zone` returns: for
    each body ('standing', 'crouching'), rings (m), bearings (rad, machine frame) and the
    detection rate per grid point (revolutions detected / revolutions tried).
    """
    bodies = list(result['bodies'])
    fig, axes = plt.subplots(1, len(bodies), subplot_kw={'projection': 'polar'},
                             figsize=(6.5 * len(bodies), 6.8))
    axes = np.atleast_1d(axes)
    need = result.get('required_rate', 0.9)
    for ax, body in zip(axes, bodies, strict=True):
        r = result['bodies'][body]
        rings = np.asarray(r['rings_m'], dtype=float)
        bearings = np.asarray(r['bearings_rad'], dtype=float)
        rate = np.asarray(r['rate'], dtype=float)  # (rings, bearings)
        th, rr = np.meshgrid(bearings, rings)
        status = np.asarray([[None if v is None else str(v) for v in row]
                             for row in r.get('status') or []], dtype=object)
        if status.shape != rate.shape:
            status = _status_from_rate(r, rate, need)  # older results: no status
        for st, colour, marker, label in (
                (dz.DETECTED, 'tab:green', 'o', f'detected (≥ {need:.0%})'),
                (dz.PARTIAL, 'gold', 'o', 'in sight, sometimes'),
                (dz.MISSED, 'tab:red', 'x', 'in sight, never (not taken for a worker)'),
                (dz.OCCLUDED, 'tab:blue', 'x', "out of sight: the site's shadow "
                                               '(truck, stack, pit)'),
                (dz.BLIND, '0.55', 'x', "out of sight: the machine's own shadow")):
            sel = status == st
            ax.scatter(th[sel], rr[sel], s=14 if marker == 'o' else 10, color=colour,
                       marker=marker, label=f'{label}: {int(sel.sum())}')
        # Machine forward up, bearings counter-clockwise (left of the machine on the left).
        ax.set_theta_zero_location('N')
        ax.set_rlim(0, float(rings.max()) + 0.5)
        ax.set_thetagrids(np.arange(0, 360, 15), fontsize=7)
        full = r.get('full_detection_radius_m')
        sub = f'\nall grid points detected up to {full:g} m' if full is not None else ''
        ax.set_title(f'{body} test body ({r.get("height_m", 0):.1f} m){sub}', fontsize=10)
        ax.legend(loc='upper left', fontsize=7, bbox_to_anchor=(-0.15, 1.12))
    fig.suptitle(title or 'detection zone', y=0.99)
    fig.text(0.5, 0.01, 'machine forward = up, bearings counter-clockwise; 1 m rings × 15°; '
             f'detected = found in ≥ {need:.0%} of {result.get("revolutions", 10)} revolutions',
             ha='center', fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


