"""The simulator's activity truth: the contract's kind names, waiting = in front of a door."""

from __future__ import annotations

from ros_cw_safety import contract as c
from ros_cw_safety.sim.scenario import load_scenario
from ros_cw_safety.sim.simulator import EventTracker, Simulator

REV = 100_000_000


def _person(oid: str, x: float, y: float, posture: str = 'standing',
            moving: bool = False) -> dict:
    return {'object_id': oid, 'class': 'worker', 'x_m': x, 'y_m': y, 'posture': posture,
            'moving': moving, 'in_motion_area': False, 'worker_id': ''}


def _run(objects_at) -> list[dict]:
    sim = Simulator(load_scenario('elevator_hall'))
    tracker = EventTracker(sim)
    out: list[dict] = []
    for k in range(40):
        out += tracker.update({'stamp_ns': k * REV, 'machine': None, 'objects': objects_at(k)})
    out += tracker.finish(40 * REV)
    return [e for e in out if e.get('event') == 'activity' and e['kind'] != c.ACTIVITY_DOOR]


def test_waiting_is_standing_still_in_front_of_an_elevator_door() -> None:
    events = _run(lambda k: [
        _person('front', 4.0, 6.5),  # 1.5 m in front of elevator 2's door
        _person('wall', 2.5, 1.5),  # standing by the far wall: not waiting for an elevator
        _person('walker', 1.5, 6.6, moving=True),
        _person('brief', 6.5, 6.8) if k < 10 else _person('brief', 6.5, 7.5, moving=True),
    ])
    waits = [(e['agent_id'], e['subject'], e['start_ns'], e['end_ns']) for e in events
             if e['kind'] == c.ACTIVITY_WAITING_ELEVATOR]
    # 'brief' stood 1 s there: shorter than the geofence's waiting_min_s, no waiting
    assert waits == [('front', 'elevator_2', 0, 40 * REV)]
    assert {e['kind'] for e in events} <= set(c.ACTIVITY_KINDS)


def test_boarding_and_sitting_use_the_contract_kinds() -> None:
    events = _run(lambda k: [_person('p', 1.5, 7.0 + 0.1 * k, moving=True),
                             _person('s', 7.0, 2.0, posture='sitting')])
    kinds = {(e['kind'], e['agent_id']) for e in events}
    assert (c.ACTIVITY_ELEVATOR_GET_ON_OFF, 'p') in kinds
    assert (c.ACTIVITY_SITTING, 's') in kinds
