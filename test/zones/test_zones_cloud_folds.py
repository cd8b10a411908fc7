"""One of a revolution's two clouds (raw, labelled) is folded into doors and pit, never both."""

from __future__ import annotations

from ros_cw_safety.zones.cloud_folds import CloudFolds


def _revolutions(folds: CloudFolds, n: int, labelled: bool, t0: float = 0.0):
    """(raw plan, labelled plan or None) per 0.1 s revolution."""
    out = []
    for k in range(n):
        t = t0 + 0.1 * k
        plans = []
        for is_labelled, at in ((False, t), (True, t + 0.03))[:2 if labelled else 1]:
            plans.append(folds.on_cloud(is_labelled, at))
            if plans[-1].pit:
                folds.pit_folded(at)  # as the node does, before the next cloud arrives
        out.append((plans[0], plans[1] if labelled else None))
    return out


def test_with_doors_each_revolution_is_folded_once_from_the_labelled_cloud() -> None:
    folds = CloudFolds(doors=True, pit=True, pit_period_s=1.0)
    revs = _revolutions(folds, 30, labelled=True)
    # The first raw cloud comes before any labelled one: folded; from then on only the labelled.
    assert revs[0][0].fold
    assert all(not raw.fold for raw, _ in revs[1:])
    assert all(lab.fold for _, lab in revs)
    # The pit takes one cloud per period (3 s of revolutions: 3 or 4 folds, not 30).
    assert 3 <= sum(lab.pit or raw.pit for raw, lab in revs) <= 4


def test_without_doors_only_the_pit_period_folds() -> None:
    folds = CloudFolds(doors=False, pit=True, pit_period_s=1.0)
    revs = _revolutions(folds, 20, labelled=True)
    assert sum(raw.fold + lab.fold for raw, lab in revs) == 2


def test_raw_cloud_takes_over_when_the_labelled_stream_stops() -> None:
    folds = CloudFolds(doors=True, pit=False, pit_period_s=1.0, labelled_timeout_s=2.0)
    _revolutions(folds, 10, labelled=True)
    # Extraction went silent at ~0.93 s: raw clouds are skipped until the timeout, then folded.
    late = _revolutions(folds, 40, labelled=False, t0=1.0)
    skipped = [raw.fold for raw, _ in late]
    assert not any(skipped[:19]) and all(skipped[21:])


def test_nothing_to_fold_without_doors_or_pit() -> None:
    folds = CloudFolds(doors=False, pit=False, pit_period_s=1.0)
    assert not any(raw.fold or lab.fold for raw, lab in _revolutions(folds, 10, labelled=True))
    assert not any(raw.fold for raw, _ in _revolutions(folds, 10, labelled=False, t0=5.0))
