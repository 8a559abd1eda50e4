"""The demo's episode metrics: how well the belief matched the truth."""

import numpy as np
import pytest

from cuav_env.recording import EpisodeLog


def _info(t: float, target: tuple[float, float, float], estimate: tuple[float, float, float] | None) -> dict:
    truth = {"t": t, "observer_position": (0.0, 0.0, 10.0), "target_position": target,
             "distance": float(np.linalg.norm(np.subtract(target, (0.0, 0.0, 10.0)))), "azimuth_deg": 0.0,
             "elevation_deg": 0.0, "in_view": True, "box": (10.0, 10.0, 30.0, 20.0)}
    est = {"has_track": estimate is not None, "position": estimate, "payload_prob": 0.9}
    return {"truth": truth, "estimate": est}


def test_estimate_metrics_split_the_range_error_from_the_position_error():
    log = EpisodeLog()
    log.add(_info(0.0, (20.0, 0.0, 10.0), None), 0.0)  # no track yet: not counted
    log.add(_info(0.1, (20.0, 0.0, 10.0), (22.0, 0.0, 10.0)), 0.0)  # 2 m long along the line of sight
    log.add(_info(0.2, (30.0, 0.0, 10.0), (32.0, 0.0, 10.0)), 0.0)
    log.add(_info(0.3, (25.0, 0.0, 10.0), (25.0, 3.0, 10.0)), 0.0)  # 3 m across it: range error ~0.18 m
    m = log.metrics((15.0, 40.0), (640, 360))
    assert m["track_fraction"] == pytest.approx(0.75)
    across = np.hypot(25.0, 3.0) - 25.0
    r = m["range_error_m"]
    assert r["bias"] == pytest.approx((2 + 2 + across) / 3)
    assert r["rmse"] == pytest.approx(np.sqrt((4 + 4 + across**2) / 3))
    assert m["position_error_m"]["median"] == pytest.approx(2.0)
    assert m["final_payload_prob"] == pytest.approx(0.9)
