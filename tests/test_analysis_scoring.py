"""The evaluation's scoring functions on hand-made traces, against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from kleiyn_newton import evaluation as ev


def _trace():
    # 4 steps of 0.5 s, 2 worlds. World 0 climbs 0.4 -> 3.0 m and succeeds at step 2; world 1 rises to 1.0 m at
    # step 1, then stays lower, never ending. Values after world 0's end belong to its next episode (masked).
    alive = np.array([[1, 1], [1, 1], [0, 1], [0, 1]], dtype=bool)  # step 2 is world 0's last: the rollout masks it
    return {
        "dt": 0.5, "success_height": 3.0, "z0": np.array([0.4, 0.4]),
        "z": np.array([[1.0, 0.8], [2.0, 1.0], [0.4, 0.9], [0.5, 0.9]]),
        "track": np.array([[0.2, 0.5], [0.4, -0.1], [9.0, 0.3], [9.0, 0.1]]),
        "tau": np.array([[[1.0, -2.0], [0.0, 4.0]], [[-3.0, 1.0], [2.0, 0.0]], [[50.0, 50.0], [-1.0, 1.0]],
                         [[50.0, 50.0], [1.0, -1.0]]]),
        "alive": alive, "ended": np.array([2, -1]), "success": np.array([True, False]),
        "fell": np.array([False, False]),
    }


def test_tracking_score_is_the_mean_over_the_episodes_steps():
    tr = _trace()
    assert ev.tracking_score(tr, np.array([0])) == pytest.approx((0.2 + 0.4) / 2)
    assert ev.tracking_score(tr, np.array([0, 1])) == pytest.approx((0.2 + 0.4 + 0.5 - 0.1 + 0.3 + 0.1) / 6)


def test_torque_stats_are_mean_and_peak_of_magnitudes_per_joint():
    tr = _trace()
    stats = ev.torque_stats(tr, np.array([0, 1]))
    # joint 0: |1|, |-3| (world 0), |0|, |2|, |-1|, |1| (world 1); joint 1: 2, 1, 4, 0, 1, 1
    np.testing.assert_allclose(stats["mean"], [8 / 6, 9 / 6])
    np.testing.assert_allclose(stats["peak"], [3.0, 4.0])


def test_joint_load_against_each_motors_ratings():
    """Mean and peak |tau| per joint as torque_stats, over the motor's rated torque, and the share of the episodes'
    steps at 95 % of its peak or more (world 0's masked steps, 50 N m, must not count)."""
    from kleiyn_newton.robot import Joint, Motor

    tr = _trace()
    motor = Motor(name="m", gear_ratio=10.0, peak_torque=4.0, rated_torque=2.0, no_load_speed=10.0, armature=0.0)
    joints = [Joint(name="a", parent="p", child="c", origin=(0, 0, 0), axis="y", motor=motor),
              Joint(name="b", parent="p", child="c", origin=(0, 0, 0), axis="y", motor=motor)]
    load = ev.joint_load(tr, np.array([0, 1]), joints)
    # alive |tau|: joint a: 1, 3, 0, 2, 1, 1; joint b: 2, 1, 4, 0, 1, 1; at peak: |tau| >= 3.8
    assert load["a"] == pytest.approx({"mean_nm": 8 / 6, "peak_nm": 3.0, "mean_over_rated": 8 / 12,
                                       "share_at_peak": 0.0})
    assert load["b"] == pytest.approx({"mean_nm": 9 / 6, "peak_nm": 4.0, "mean_over_rated": 9 / 12,
                                       "share_at_peak": 1 / 6})


def test_climb_metrics_by_hand():
    tr = _trace()
    m = ev.climb_metrics(tr, np.array([0, 1]))
    assert m["success_rate"] == 0.5 and m["falls"] == 0 and m["episodes"] == 2
    assert m["time_to_3m_s"] == pytest.approx(1.5)  # ended at step 2: (2 + 1) * 0.5 s
    assert m["max_height_m"] == pytest.approx((3.0 + 1.0) / 2)
    # world 0: 2.6 m in 1.5 s; world 1: 0.6 m by its highest point, step 1 (1.0 s)
    assert m["mean_climb_speed_mps"] == pytest.approx((2.6 / 1.5 + 0.6 / 1.0) / 2)
    assert m["climbed"] == 2
    assert m["fall_height_m"] is None and m["time_to_fall_s"] is None  # no falls


def test_fall_height_and_time_are_the_fallen_episodes():
    """World 1 falls at step 2 (1.5 s) from its highest waist, 1.0 m (step 1); world 0's success does not count."""
    tr = _trace()
    tr["fell"] = np.array([False, True])
    tr["ended"] = np.array([2, 2])
    tr["alive"][2:, 1] = False
    m = ev.climb_metrics(tr, np.array([0, 1]))
    assert m["falls"] == 1
    assert m["fall_height_m"] == pytest.approx(1.0) and m["time_to_fall_s"] == pytest.approx(1.5)


def test_tracking_score_without_falls_leaves_out_the_fallen_episodes():
    """World 1 falls (its steps score 0.5, -0.1, 0.3, 0.1): the score without falls is world 0's alone, (0.2 + 0.4) / 2;
    with every episode fallen there is none."""
    tr = _trace()
    tr["fell"] = np.array([False, True])
    m = ev.climb_metrics(tr, np.array([0, 1]))
    assert m["tracking_score"] == pytest.approx((0.2 + 0.4 + 0.5 - 0.1 + 0.3 + 0.1) / 6)
    assert m["tracking_score_without_falls"] == pytest.approx((0.2 + 0.4) / 2)
    # rows in another order: the fallen world is still world 1, whatever its position among the rows
    m = ev.climb_metrics(tr, np.array([1, 0]))
    assert m["tracking_score_without_falls"] == pytest.approx((0.2 + 0.4) / 2)
    tr["fell"] = np.array([True, True])
    assert ev.climb_metrics(tr, np.array([0, 1]))["tracking_score_without_falls"] is None


def test_climb_speed_leaves_out_episodes_that_did_not_climb():
    """A settling bump after the spawn (world 1 here: 5 cm in the first 0.5 s step, 0.1 m/s) is below
    CLIMB_MIN_GAIN_M: it must not count as a climb; with no episode climbing there is no speed to report."""
    tr = _trace()
    tr["z"][:, 1] = [0.45, 0.42, 0.41, 0.40]
    m = ev.climb_metrics(tr, np.array([0, 1]))
    assert m["climbed"] == 1 and m["mean_climb_speed_mps"] == pytest.approx(2.6 / 1.5)
    m1 = ev.climb_metrics(tr, np.array([1]))
    assert m1["climbed"] == 0 and m1["mean_climb_speed_mps"] is None and m1["max_height_m"] == pytest.approx(0.45)


def test_velocity_error_integral_by_hand():
    tr = _trace()
    tr["vz"] = np.array([[0.5, 0.0], [0.3, 0.5], [7.0, 1.0], [7.0, 0.5]])
    # world 0: (0.5-0.5)^2 + (0.3-0.5)^2 = 0.04 over its 2 steps; world 1: 0.25 + 0 + 0.25 + 0 = 0.5; dt 0.5 s
    assert ev.velocity_error_integral(tr, np.array([0, 1]), 0.5) == pytest.approx((0.04 + 0.5) / 2 * 0.5)


def test_stairs_metrics_by_hand():
    """Risers crossed: the waist's largest rise (up) or drop (down) from its start over the episode's steps, in
    risers; over the stairs: 3 risers (less half a riser's slack) without a fall."""
    tr = {
        "z0": np.array([0.4, 0.4, 0.4]),
        # world 0 rises 0.45 m by step 2; world 1 rises 0.6 m at step 1, then fell (its step 2 is masked);
        # world 2 first dips below its start, then rises 0.2 m
        "z": np.array([[0.55, 1.0, 0.3], [0.7, 1.0, 0.5], [0.85, 9.0, 0.6]]),
        "alive": np.array([[1, 1, 1], [1, 1, 1], [1, 0, 1]], dtype=bool),
        "fell": np.array([False, True, False]),
    }
    up = ev.stairs_metrics(tr, np.arange(3), 0.15, up=True)
    assert up["steps_crossed"] == pytest.approx((3.0 + 4.0 + 0.2 / 0.15) / 3)
    assert up["stairs_success_rate"] == pytest.approx(1 / 3)  # world 1 got higher, but fell
    down = ev.stairs_metrics(tr, np.arange(3), 0.1, up=False)  # only world 2 went below its start, by 0.1 m
    assert down["steps_crossed"] == pytest.approx(1.0 / 3) and down["stairs_success_rate"] == 0.0


def test_climb_table_shows_the_score_without_falls_beside_the_papers():
    from kleiyn_newton.analysis.climb import markdown

    row = {"roughness_m": 0.03, "wall_width_m": 0.9, "vz_ref_mps": 0.5, "success_rate": 0.5, "time_to_3m_s": 7.0,
           "mean_climb_speed_mps": 0.3, "tracking_score": 0.25, "tracking_score_without_falls": 0.75, "falls": 1,
           "episodes": 2, "fall_height_m": 2.0}
    assert "| 0.250 (0.750) | 1/2 |" in markdown([row])
    assert "| 0.250 (-) |" in markdown([{**row, "tracking_score_without_falls": None}])


def test_vz_spike_is_each_episodes_percentile_above_its_median():
    """World 0's alive steps: v_z 0.1, 0.3 (percentile 100 less median 0.2: 0.1); world 1's: 0.0, 0.2, 0.2, 1.0
    (0.8 above its median 0.2). With q = 100 the percentile is the largest step."""
    tr = _trace()
    tr["vz"] = np.array([[0.1, 0.0], [0.3, 0.2], [5.0, 0.2], [5.0, 1.0]])
    assert ev.vz_spike(tr, np.array([0, 1]), q=100) == pytest.approx((0.1 + 0.8) / 2)
    # q = 50: the percentile is the median, no spike
    assert ev.vz_spike(tr, np.array([1]), q=50) == pytest.approx(0.0)
    tr["alive"][:] = False
    assert ev.vz_spike(tr, np.array([0, 1])) is None
