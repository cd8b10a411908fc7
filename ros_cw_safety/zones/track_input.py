"""
The tracker's (or identity fusion's) track statuses as agents and the bucket (pure).

Shared by the ``geofence`` node and the offline replay (:mod:`ros_cw_safety.zones.replay`), so
both decide on exactly the same agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping

from ros_cw_safety.zones.alerts import Bucket
from ros_cw_safety.zones.framework import Agent


def _f(values: Mapping[str, str], key: str, default: float = math.nan) -> float:
    try:
        return float(values.get(key, default))
    except (TypeError, ValueError):
        return math.nan


def _b(values: Mapping[str, str], key: str, default: bool = False) -> bool:
    v = values.get(key)
    return default if v is None else str(v).strip().lower() in ('true', '1', 'yes')


@dataclass
class ParsedTracks:
    """Agents (people), the freshest bucket, identities by track id, bad statuses."""

    agents: list[Agent] = field(default_factory=list)
    bucket: Bucket | None = None
    identities: dict[int, tuple[str, str, str]] = field(default_factory=dict)
    bad: int = 0


def parse_tracks(
    statuses: Iterable[tuple[str, str, Mapping[str, str]]], agent_classes: tuple[str, ...],
) -> ParsedTracks:
    """``statuses``: (status name, message, key values) of a tracks DiagnosticArray."""
    out = ParsedTracks()
    buckets = []
    for name, message, v in statuses:
        if not name.startswith('track/'):
            continue
        try:
            tid = int(v.get('id', name.split('/', 1)[1]))
        except ValueError:
            out.bad += 1
            continue
        x, y = _f(v, 'x_m'), _f(v, 'y_m')
        if not (math.isfinite(x) and math.isfinite(y)):
            out.bad += 1
            continue
        vx, vy = _f(v, 'vx_mps', 0.0), _f(v, 'vy_mps', 0.0)
        vx, vy = (vx, vy) if math.isfinite(vx) and math.isfinite(vy) else (0.0, 0.0)
        cls = v.get('class', message or 'unknown')
        if 'identity' in v:
            out.identities[tid] = (v.get('worker_id', ''), v.get('worker_name', ''),
                                   v['identity'])
        if cls == 'bucket':
            seen = _f(v, 'last_seen_ns', 0.0)
            buckets.append(Bucket(x, y, vx, vy, int(seen) if math.isfinite(seen) else 0))
        elif cls in agent_classes:
            out.agents.append(Agent(tid, x, y, vx, vy, v.get('status', 'moving'),
                                    _b(v, 'occluded'), _b(v, 'confirmed', True),
                                    height_m=_f(v, 'height_m'), age_s=_f(v, 'age_s')))
    out.bucket = max(buckets, key=lambda b: b.last_seen_ns, default=None)
    return out
