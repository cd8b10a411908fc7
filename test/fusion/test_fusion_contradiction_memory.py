"""The contradiction memory of identity fusion penalises a pair for a while, not for good."""

from __future__ import annotations

from ros_cw_safety.fusion.identity import FusionConfig, IdentityFusion

S = 1_000_000_000


def test_a_pair_once_decisively_against_is_penalised_then_forgotten() -> None:
    cfg = FusionConfig(contradiction_memory_s=60.0)
    fusion = IdentityFusion(cfg)
    decisive = cfg.match_llr + 5.0
    assert fusion._remember('b1', 7, decisive, 0) == decisive
    # Fresh evidence for the pair is overruled while the contradiction is remembered ...
    held = fusion._remember('b1', 7, -30.0, 10 * S)
    assert held > cfg.match_llr * 0.5
    # ... until it has faded below decisive: then the pair's own evidence counts again
    # (a faded cost stays positive, and a positive cost never beats 'not tracked').
    assert fusion._remember('b1', 7, -30.0, 300 * S) == -30.0
    assert fusion._remember('b1', 7, -2.0, 301 * S) == -2.0
    # Other pairs were never affected.
    assert fusion._remember('b2', 7, -1.0, 10 * S) == -1.0
