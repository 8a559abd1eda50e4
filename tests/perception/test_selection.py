"""Which track the pipeline reports: most-updated and sticky by default; after a designation, the nearest to
the designated intruder, gated, never a track known to be another intruder."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from perception.pipeline import Perception
from perception.pipeline.selection import TrackSelector
from perception.tracking import PositionMeasurement


@dataclass
class FakeTrack:
    """What the selector reads of a track: id, time, updates, status and a constant-velocity state."""

    id: int
    position: tuple[float, float, float]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    t: float = 0.0
    n_updates: int = 10
    confirmed: bool = False  # only read for the tracks that are not trusted
    last_update_source: str = "camera"
    x: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.x = np.array([*self.position, *self.velocity], dtype=float)

    @property
    def last_update_t(self) -> float:
        return self.t

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        x = self.x.copy()
        x[:3] += x[3:] * max(0.0, t - self.t)
        return x, np.eye(6)


def selector() -> TrackSelector:
    return TrackSelector(gate_m=15.0, gate_speed_m_s=10.0, gate_max_m=150.0)


def test_without_designation_the_most_updated_track_is_kept_while_trusted():
    sel = selector()
    a, b = FakeTrack(1, (0, 0, 30), n_updates=5), FakeTrack(2, (40, 0, 30), n_updates=9)
    assert sel.best([a, b]) is b
    b2 = FakeTrack(2, (40, 0, 30), n_updates=9)
    a.n_updates = 50  # more updates do not take the report over
    assert sel.best([a, b2]) is b2
    assert sel.best([a]) is a  # b lost: the other trusted track
    assert sel.best([]) is None


def test_a_designation_picks_the_nearest_track_not_the_most_seen_one():
    sel = selector()
    sel.designate(0.0, (40.0, 0.0, 30.0))
    seen_most = FakeTrack(1, (0, 0, 30), n_updates=90)
    designated = FakeTrack(2, (42, 1, 30), n_updates=5)
    assert sel.best([seen_most, designated], [seen_most, designated]) is designated


def test_a_nearer_tentative_track_holds_the_report_back():
    sel = selector()
    sel.designate(0.0, (40.0, 0.0, 30.0))
    trusted_far = FakeTrack(1, (30, 0, 30))  # inside the gate, 10 m off
    tentative_near = FakeTrack(2, (40.5, 0, 30))
    assert sel.best([trusted_far], [trusted_far, tentative_near]) is None
    # nor does the radar cue hand the report to the farther track meanwhile
    assert sel.cue([trusted_far], {1: 5, 2: 0}, [trusted_far, tentative_near]) is None
    assert sel.best([trusted_far, tentative_near], [trusted_far, tentative_near]) is tentative_near


def test_a_confirmed_but_untrusted_track_does_not_hold_the_report_back():
    """A low-confidence camera track (confirmed, never trusted) near the expected position blocks nothing."""
    sel = selector()
    sel.designate(0.0, (40.0, 0.0, 30.0))
    trusted = FakeTrack(1, (30, 0, 30))
    doubtful = FakeTrack(2, (40.5, 0, 30), confirmed=True)
    assert sel.best([trusted], [trusted, doubtful]) is trusted


def test_the_gate_grows_with_time_and_is_capped():
    sel = selector()
    sel.designate(0.0, (0.0, 0.0, 30.0))
    far = FakeTrack(1, (40, 0, 30), t=1.0)  # 40 m > 15 + 10 x 1 s
    assert sel.best([far], [far]) is None
    later = FakeTrack(1, (40, 0, 30), t=3.0)  # 40 m < 15 + 10 x 3 s
    assert sel.best([later], [later]) is later
    sel.designate(0.0, (0.0, 0.0, 30.0))
    very_late = FakeTrack(3, (200, 0, 30), t=100.0)  # the gate stops at 150 m
    assert sel.best([very_late], [very_late]) is None


def test_the_expected_position_moves_with_the_last_reported_velocity():
    sel = selector()
    sel.designate(0.0, (0.0, 0.0, 30.0))
    tr = FakeTrack(1, (0, 0, 30), velocity=(8.0, 0.0, 0.0))
    assert sel.best([tr], [tr]) is tr
    sel.note(tr, 0.0)
    # lost; 5 s later a track 40 m ahead along its course and one 40 m behind its start
    ahead, behind = FakeTrack(2, (40, 0, 30), t=5.0), FakeTrack(3, (-40, 0, 30), t=5.0)
    assert sel.best([behind, ahead], [behind, ahead]) is ahead


def test_another_intruder_seen_beside_the_designated_one_is_never_taken_for_it():
    sel = selector()
    sel.designate(0.0, (0.0, 0.0, 30.0))
    mine, other = FakeTrack(1, (0, 0, 30)), FakeTrack(2, (25, 0, 30))  # both updated by the scan at t = 0
    assert sel.best([mine, other], [mine, other]) is mine
    sel.note(mine, 0.0)
    # the designated track is lost: the other intruder is nearest the expected position but known to be
    # another one (two tracks updated by one scan are two objects)
    other_near = FakeTrack(2, (1, 0, 30), t=0.5)
    assert sel.best([other_near], [other_near]) is None
    assert sel.cue([other_near], {2: 9}, [other_near]) is None
    fresh = FakeTrack(4, (2, 0, 30), t=0.5)
    assert sel.best([other_near, fresh], [other_near, fresh]) is fresh


def test_a_teammates_update_at_the_same_stamp_is_not_the_same_scan():
    """Another observer's frame carries the same time stamp as the observer's own: a track it updated beside
    the designated one is not proved to be another intruder (the same layout as the test above)."""
    sel = selector()
    sel.designate(0.0, (0.0, 0.0, 30.0))
    mine, other = FakeTrack(1, (0, 0, 30)), FakeTrack(2, (25, 0, 30), last_update_source="teammate")
    assert sel.best([mine, other], [mine, other]) is mine
    sel.note(mine, 0.0)
    other_near = FakeTrack(2, (1, 0, 30), t=0.5)
    assert sel.best([other_near], [other_near]) is other_near


def test_a_second_track_on_the_designated_intruder_stays_eligible():
    """A tracker may start a second track on the intruder while the first coasts on a wrong prediction, 20 m
    off: the two are never updated by the same scan, so the second is not taken for another intruder."""
    sel = selector()
    sel.designate(0.0, (0.0, 0.0, 30.0), (5.0, 0.0, 0.0))
    coasting = FakeTrack(1, (0, 0, 30), velocity=(5.0, 0.0, 0.0), t=0.0)
    assert sel.best([coasting], [coasting]) is coasting
    second = FakeTrack(2, (20, 0, 30), t=0.4)  # updated after the first's last update
    assert sel.best([coasting, second], [coasting, second]) is coasting
    assert sel.best([second], [second]) is second  # the first is lost


def test_radar_cue_after_a_designation_is_the_nearest_gated_one():
    sel = selector()
    counts = {1: 9, 2: 3}
    far, near = FakeTrack(1, (100, 0, 30)), FakeTrack(2, (5, 0, 30))
    assert sel.cue([far, near], counts) is far  # most radar updates
    assert sel.cue([], counts) is None
    sel.designate(0.0, (0.0, 0.0, 30.0))
    assert sel.cue([far, near], counts, [far, near]) is near
    assert sel.cue([far], counts, [far]) is None


def test_the_gate_cap_may_not_be_below_the_gate():
    from perception.pipeline import PerceptionConfig
    from perception.validation import ConfigError

    with pytest.raises(ConfigError, match=r"designation_gate_max_m: 10.0 is not allowed; expected >= "
                                          r"designation_gate_m \(15.0\)"):
        PerceptionConfig(designation_gate_max_m=10.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"t": float("nan"), "position": (0, 0, 0)}, "t=nan"),
    ({"t": 0.0, "position": (0, 0)}, "position"),
    ({"t": 0.0, "position": (0, 0, float("inf"))}, "position"),
    ({"t": 0.0, "position": (0, 0, 0), "velocity": (1, 2)}, "velocity"),
])
def test_designate_names_a_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        selector().designate(**kwargs)


def test_perception_reports_the_designated_radar_target_and_reset_forgets_it():
    """Two radar targets 400 m apart: the pipeline reports the more-seen one, or the designated one."""
    def run(designate: bool) -> float:
        perc = Perception("radar_only")
        if designate:
            perc.designate(0.0, np.array([400.0, 0.0, 50.0]))
        for k in range(8):
            t = float(k)
            ms = [PositionMeasurement(t, np.array([1.0 + 0.1 * k, 0.0, 50.0]), np.eye(3), "radar", 1)]
            if k >= 3:  # the designated one appears later: fewer updates
                ms.append(PositionMeasurement(t, np.array([400.0, 0.0, 50.0]), np.eye(3), "radar", 2))
            perc.update_radar(t, ms)
        est = perc.estimate(7.0)
        assert est is not None
        return float(est.position[0])

    assert run(designate=False) == pytest.approx(1.7, abs=2.0)
    assert run(designate=True) == pytest.approx(400.0, abs=2.0)
    perc = Perception("radar_only")
    perc.designate(0.0, np.array([400.0, 0.0, 50.0]))
    perc.reset()
    assert not perc._selector.designated
