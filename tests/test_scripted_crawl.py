"""scripts/scripted_crawl.py's gait schedule (no physics): the aims it hands the env, checked against what each
phase must do by hand: the push moves every stance foot through the stroke, each leg swings once a cycle and only
then leaves its wall, no aim jumps between control steps, and the foot sharing the swinging foot's wall presses
harder only during that swing."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("scripted_crawl", REPO / "scripts" / "scripted_crawl.py")
crawl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(crawl)

LEGS = ("FL", "FR", "BL", "BR")


def _args(gait: str, **kw) -> argparse.Namespace:
    a = dict(press=0.10, clearance=0.03, partner_press=0.0, drop_high=0.18, drop_low=0.26, push=0.4, swing=0.25,
             settle=0.1, gait=gait, order=["FL", "BR", "FR", "BL"])
    a.update(kw)
    return argparse.Namespace(**a)


def _trace(args, dt=0.005, cycles=2):
    period = crawl.gait_period(args)[1]
    t = np.arange(0.0, cycles * period, dt)
    aims = [crawl.foot_targets(float(x), args, LEGS) for x in t]
    press = np.array([[a[leg][0] for leg in LEGS] for a in aims])
    drop = np.array([[a[leg][1] for leg in LEGS] for a in aims])
    return t, press, drop


def test_periods_add_up_by_hand():
    assert crawl.gait_period(_args("phased")) == pytest.approx((0.35, 0.4 + 4 * 0.35))
    assert crawl.gait_period(_args("interleaved")) == pytest.approx((0.75, 4 * 0.75))


def test_phased_push_moves_every_foot_through_the_stroke_then_each_leg_swings_once():
    args = _args("phased")
    # Mid-push: every foot pressing, halfway down the stroke (smoothstep(0.5) = 0.5).
    mid = crawl.foot_targets(0.2, args, LEGS)
    assert all(mid[leg] == pytest.approx((0.10, 0.22)) for leg in LEGS)
    t, press, drop = _trace(args)
    off = press < 0.0  # a foot short of its wall: only the swinging one, for part of its swing
    period = crawl.gait_period(args)[1]
    for k, leg in enumerate(LEGS):
        order_pos = args.order.index(leg)
        start = 0.4 + order_pos * 0.35  # its swing within the cycle
        in_swing = ((t % period) >= start) & ((t % period) < start + 0.25)
        assert not (off[:, k] & ~in_swing).any()
        assert off[:, k].any()
    assert (off.sum(axis=1) <= 1).all()  # never two feet off at once
    # After its swing a leg waits at the top of the stroke until the next push.
    after = crawl.foot_targets(0.4 + 0.25 + 0.05, args, LEGS)  # FL swung, the others not yet
    assert after["FL"][1] == pytest.approx(0.18) and after["BR"][1] == pytest.approx(0.26)


def test_interleaved_legs_are_staggered_by_a_quarter_stroke_and_return_to_the_top():
    args = _args("interleaved")
    # At the end of segment 0's push (FL about to swing): FL at the bottom, BR (next to swing) a quarter stroke
    # above, then FR, then BL, which swung last.
    aim = crawl.foot_targets(0.4 - 1e-9, args, LEGS)
    assert [aim[leg][1] for leg in args.order] == pytest.approx([0.26, 0.24, 0.22, 0.20])
    # Just after FL's swing, through the settle, it stays at the top of the stroke.
    for t in (0.4 + 0.25, 0.4 + 0.25 + 0.09):
        assert crawl.foot_targets(t, args, LEGS)["FL"] == pytest.approx((0.10, 0.18))


@pytest.mark.parametrize("gait", ["phased", "interleaved"])
def test_no_aim_jumps_between_control_steps(gait):
    args = _args(gait, partner_press=0.1)
    _, press, drop = _trace(args, dt=0.001)
    # The fastest moves by hand [m/s]: off the wall, the swing's half sine, (press + clearance) pi / swing, or the
    # partner's, partner_press pi 1.5 / swing; up, the stroke in the swing's middle half at smoothstep's steepest 1.5.
    dt = 0.001
    fastest_press = max((0.10 + 0.03) * np.pi / 0.25, 0.1 * np.pi * 1.5 / 0.25)
    fastest_drop = 0.08 * 1.5 / (0.5 * 0.25)
    assert np.abs(np.diff(press, axis=0)).max() <= 1.01 * fastest_press * dt
    assert np.abs(np.diff(drop, axis=0)).max() <= 1.01 * fastest_drop * dt


def test_the_partner_presses_harder_only_while_its_neighbour_swings():
    args = _args("phased", partner_press=0.1)
    # A third of the way into FL's swing the partner's extra press is sin(pi * 0.5) = the whole 0.1 m.
    aim = crawl.foot_targets(0.4 + 0.25 / 3, args, LEGS)
    assert aim["FR"][0] == pytest.approx(0.20) and aim["BL"][0] == pytest.approx(0.10)
    assert crawl.foot_targets(0.4 + 0.25 + 0.05, args, LEGS)["FR"][0] == pytest.approx(0.10)  # settling
