"""The policy node pairs odom and gait_state by stamp whatever order they arrive in."""
from __future__ import annotations

import random
from types import SimpleNamespace

from elm_footstep.nodes.policy import StateHalves


def _msg(kind: str, k: int) -> SimpleNamespace:
    sec, nsec = divmod(k * 2_500_000, 1_000_000_000)
    return SimpleNamespace(kind=kind, k=k, header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nsec)))


def _feed(h: StateHalves, msgs) -> list[tuple[int, int]]:
    out = []
    for m in msgs:
        pair = h.add_odom(m) if m.kind == "odom" else h.add_gait(m)
        if pair is not None:
            odom, gait = pair
            assert odom.kind == "odom" and gait.kind == "gait"
            out.append((odom.k, gait.k))
    return out


def test_every_state_answered_once_in_order_whatever_the_interleaving():
    rng = random.Random(3)
    n = 2000
    odom = [_msg("odom", k) for k in range(n)]
    gait = [_msg("gait", k) for k in range(n)]
    # merge the two ordered streams with random relative delays (gait often a few states behind)
    merged, i, j = [], 0, 0
    while i < n or j < n:
        if j >= n or (i < n and rng.random() < 0.5 + 0.3 * (j - i > 3) - 0.3 * (i - j > 3)):
            merged.append(odom[i]); i += 1
        else:
            merged.append(gait[j]); j += 1
    h = StateHalves()
    pairs = _feed(h, merged)
    assert pairs == [(k, k) for k in range(n)]
    assert h.dropped == 0


def test_a_state_missing_a_half_is_dropped_and_the_rest_answered():
    msgs = []
    for k in range(50):
        if k != 20:
            msgs.append(_msg("gait", k))  # gait of state 20 lost
        msgs.append(_msg("odom", k))
    h = StateHalves()
    pairs = _feed(h, msgs)
    assert [p[0] for p in pairs] == [k for k in range(50) if k != 20]
    assert h.dropped == 1


def test_unpaired_halves_are_bounded_and_cleared():
    h = StateHalves(keep=8)
    assert _feed(h, [_msg("odom", k) for k in range(100)]) == []
    assert len(h._odom) == 8 and h.dropped == 92
    h.clear()
    assert h.dropped == 100 and not h._odom
    # a restarted sim bridge (time back to zero) pairs again
    assert _feed(h, [_msg("gait", 0), _msg("odom", 0)]) == [(0, 0)]
