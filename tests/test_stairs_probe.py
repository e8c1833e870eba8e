"""scripts/stairs_probe.py's foot statistics (no physics), on a hand-built trace whose swings, riser contacts and
still steps are counted by hand."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("stairs_probe", REPO / "scripts" / "stairs_probe.py")
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)

LEGS = ("FL", "FR", "BL", "BR")
DT = 0.02


def _trace():
    """One world, 20 steps, its episode ending at 18. FL: on a tread for steps 0-3, a clean swing 4-7 rising to 0.25 m
    from its liftoff height 0.05 m, on a tread 8-9, then a stubbed swing: air 10-11 (0.08 m), against a riser's face
    12-13 (force mostly horizontal), air 14-15, and on a tread from 16. FR: on a tread throughout. BL: never touches.
    BR: leaves its tread at 10 and has not come back when the episode ends."""
    steps = 20
    pos = np.zeros((steps, 1, 4, 3))
    force = np.zeros((steps, 1, 4, 3))
    tread = np.array([3.0, 0.0, 40.0])  # |f_xy| / |f| = 0.075
    face = np.array([30.0, 4.0, 5.0])  # |f_xy| / |f| = 0.986
    pos[:, 0, 0, 2] = 0.05
    pos[4:8, 0, 0, 2] = [0.10, 0.20, 0.25, 0.15]
    pos[10:16, 0, 0, 2] = [0.07, 0.08, 0.06, 0.06, 0.07, 0.06]
    force[0:4, 0, 0] = tread
    force[8:10, 0, 0] = tread
    force[12:14, 0, 0] = face
    force[16:, 0, 0] = tread
    force[:, 0, 1] = tread
    force[:10, 0, 3] = tread
    alive = np.ones((steps, 1), dtype=bool)
    alive[18:] = False
    vx = np.full((steps, 1), 0.4)
    vx[13:17] = 0.0  # stands still from one step after the riser contact began (12) to 16
    vx[2] = 0.05  # and once, long before any riser contact
    body_touch = np.zeros((steps, 1), dtype=bool)
    body_touch[[5, 6, 19]] = True  # the last one after the episode's end
    stumble = np.zeros((steps, 1), dtype=bool)  # the reward kernel's term: on for the face contact, and after the end
    stumble[[12, 13, 19]] = True
    pos[:, 0, :2, 0] += 1.0  # the front feet a metre ahead of the hind ones (x), for the tread gap
    return {"pos": pos, "force": force, "stumble": stumble, "body_touch": body_touch, "vx": vx, "alive": alive,
            "dt": DT, "origin": np.array([[-0.3, 0.0, 0.3]])}


def test_foot_stats_by_hand():
    s = probe.foot_stats(_trace(), LEGS, riser_m=0.15)
    front, hind = s["front"], s["hind"]
    # FL's two swings (FR never leaves its tread): 4-7, 0.25 - 0.05 over its liftoff point; 10-15 (the riser touch is
    # part of it, not a landing), 0.08 - 0.05.
    assert front["swings"] == 2
    assert front["lift_m"] == pytest.approx((0.20 + 0.03) / 2)
    assert front["swing_s"] == pytest.approx((4 + 6) / 2 * DT)
    assert front["over_riser_share"] == 0.5 and front["stubbed_share"] == 0.5
    assert front["swings_per_s"] == pytest.approx(2 / (18 * DT * 2))  # 18 steps alive, two front feet
    assert front["riser_contact_share"] == pytest.approx(2 / (18 * 2))  # FL on the face for steps 12-13
    # BR leaves at 10 and has not landed by the episode's end: no finished swing; BL never touched anything.
    assert hind["swings"] == 0 and hind["lift_m"] is None and hind["riser_contact_share"] == 0.0
    assert s["still_share"] == pytest.approx(5 / 18)  # steps 2 and 13-16
    assert s["still_at_riser_share"] == pytest.approx(4 / 5)  # 13-16 follow the contact; 2 does not
    assert s["stumble_share"] == pytest.approx(2 / 18)  # the face contact's steps inside the episode
    assert s["body_touch_share"] == pytest.approx(2 / 18)
    assert s["still_untouched_tread_gap"] is None  # no tread function: flat ground
    assert s["mean_vx_mps"] == pytest.approx((0.4 * 13 + 0.05) / 18)


def test_tread_gap_where_it_stands_still():
    """Stairs whose treads are 0.35 m deep beyond a 0.8 m half plateau: relative to the cell centre (origin x = -0.3)
    the front feet stand at x = 1.3 (tread 2: 0.8 + 0.35 <= 1.3 < 0.8 + 0.7), the hind feet at x = 0.3 (the plateau,
    tread 0). The one still step without a riser touch (step 2) has them two treads apart."""
    tr_ = _trace()
    tread_of = lambda x, y: np.clip(np.floor((np.maximum(abs(x), abs(y)) - 0.8) / 0.35) + 1, 0, None)  # noqa: E731
    s = probe.foot_stats(tr_, LEGS, riser_m=0.15, tread_of=tread_of)
    assert s["still_untouched_tread_gap"] == pytest.approx(2.0)
