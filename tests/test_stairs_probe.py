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
    """One world, 20 steps. FL: on a tread for steps 0-3, in the air 4-7 rising to 0.20 m over its liftoff height
    0.05 m, lands 8-11 against a riser (force mostly horizontal), air 12-14 (0.03 m up), down 15-19. FR: on the
    ground throughout. BL: never touches. BR: leaves at 10 and is still airborne when the episode ends at 18."""
    steps = 20
    pos = np.zeros((steps, 1, 4, 3))
    force = np.zeros((steps, 1, 4, 3))
    tread = np.array([3.0, 0.0, 40.0])  # |f_xy| / |f| = 0.075
    face = np.array([30.0, 4.0, 5.0])  # |f_xy| / |f| = 0.986; |f_xy| = 30.3 > 5 |f_z| = 25: a stumble too
    pos[:, 0, 0, 2] = 0.05
    pos[4:8, 0, 0, 2] = [0.10, 0.20, 0.25, 0.15]
    pos[12:15, 0, 0, 2] = [0.06, 0.08, 0.07]
    force[0:4, 0, 0] = tread
    force[8:12, 0, 0] = face
    force[15:, 0, 0] = tread
    force[:, 0, 1] = tread
    force[:10, 0, 3] = tread
    alive = np.ones((steps, 1), dtype=bool)
    alive[18:] = False
    vx = np.full((steps, 1), 0.4)
    vx[9:13] = 0.0  # stands still from one step after the riser contact began (8) to 12
    vx[2] = 0.05  # and once, long before any riser contact
    return {"pos": pos, "force": force, "vx": vx, "alive": alive, "dt": DT}


def test_foot_stats_by_hand():
    s = probe.foot_stats(_trace(), LEGS, riser_m=0.15)
    front, hind = s["front"], s["hind"]
    # FL's two swings (steps 4-7 and 12-14; FR never lifts): 0.25 - 0.05 and 0.08 - 0.05 over their liftoff points.
    assert front["swings"] == 2
    assert front["lift_m"] == pytest.approx((0.20 + 0.03) / 2)
    assert front["swing_s"] == pytest.approx((4 + 3) / 2 * DT)
    assert front["over_riser_share"] == 0.5
    assert front["swings_per_s"] == pytest.approx(2 / (18 * DT * 2))  # 18 steps alive, two front feet
    assert front["riser_contact_share"] == pytest.approx(4 / (18 * 2))  # FL on the face for steps 8-11
    # BR lifts off at 10 and has not landed by the episode's end: no finished swing; BL never touched anything.
    assert hind["swings"] == 0 and hind["lift_m"] is None and hind["riser_contact_share"] == 0.0
    assert s["still_share"] == pytest.approx(5 / 18)  # steps 2 and 9-12
    assert s["still_at_riser_share"] == pytest.approx(4 / 5)  # 9-12 follow the contact; 2 does not
    assert s["stumble_share"] == pytest.approx(4 / 18)  # the face contact; a tread force never is
    assert s["mean_vx_mps"] == pytest.approx((0.4 * 13 + 0.05) / 18)
