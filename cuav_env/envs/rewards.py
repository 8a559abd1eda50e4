"""The pursuit reward, a pure function of what happened in one step (testable alone).

    r = w_view   * in_view * (1 - (u^2 + v^2) / 2)          target seen, near the centre
      + w_range  * (1 inside the stand-off band, else exp(-(d_out / range_scale)^2))
      - w_smooth * |a - a_prev|^2 / 4                        smooth control
      - crash_penalty  (once, when the observer crashes)

u, v are the box centre in half-image units (-1..1); d_out is how far the range is
outside the band. Each step's terms are in ``info["reward_terms"]``.
"""

from __future__ import annotations

import math

from cuav_env.config import RewardConfig


def pursuit_reward(cfg: RewardConfig, *, in_view: bool, box_u: float, box_v: float, distance: float,
                   action: tuple[float, ...], prev_action: tuple[float, ...], crashed: bool
                   ) -> tuple[float, dict[str, float]]:
    """Total reward and its weighted terms."""
    view = (1.0 - 0.5 * min(2.0, box_u * box_u + box_v * box_v)) if in_view else 0.0
    lo, hi = cfg.standoff
    outside = lo - distance if distance < lo else (distance - hi if distance > hi else 0.0)
    rng = math.exp(-((outside / cfg.range_scale) ** 2))
    smooth = sum((a - b) ** 2 for a, b in zip(action, prev_action, strict=True)) / 4.0
    terms = {
        "view": cfg.w_view * view,
        "range": cfg.w_range * rng,
        "smooth": -cfg.w_smooth * smooth,
        "crash": -cfg.crash_penalty if crashed else 0.0,
    }
    return sum(terms.values()), terms
