"""The contradiction memory of identity fusion: a pair once decisively against stays barred."""

from __future__ import annotations

from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion

S = 1_000_000_000


def test_a_pair_once_decisively_against_is_never_matched_again_on_that_track() -> None:
    cfg = FusionConfig(contradiction_memory_s=60.0)
    fusion = IdentityFusion(cfg)
    decisive = cfg.match_llr + 5.0
    assert fusion._remember('b1', 7, decisive, 0) == decisive
    # Fresh evidence for the pair is overruled while the contradiction fades ...
    assert fusion._remember('b1', 7, -30.0, 10 * S) > cfg.match_llr * 0.5
    # ... and the faded cost stays positive, so the pair never beats 'not tracked' again.
    assert 0.0 < fusion._remember('b1', 7, -30.0, 300 * S) < 0.1
    # A weaker contradiction is not remembered, and other pairs are unaffected.
    assert fusion._remember('b2', 7, cfg.match_llr - 1.0, 0) == cfg.match_llr - 1.0
    assert fusion._remember('b2', 7, -1.0, S) == -1.0
    assert fusion._remember('b1', 8, -1.0, 10 * S) == -1.0


def test_the_memory_can_be_switched_off() -> None:
    fusion = IdentityFusion(FusionConfig(contradiction_memory_s=0.0))
    assert fusion._remember('b1', 7, 20.0, 0) == 20.0
    assert fusion._remember('b1', 7, -3.0, S) == -3.0
