"""policies: anything that maps the env's observation to an action (scripted or learned)."""

from __future__ import annotations

from pathlib import Path

from perception.validation import ConfigError, check_number

EVAL_SEED = 1000
"""The default first evaluation seed: away from the training seeds (0, 1, ...), whose first episodes
training resets with."""

SCRIPTED = ("pure_pursuit", "proportional_navigation", "radar_cued_search", "hover_and_watch")
"""The scripted policies :func:`make_policy` knows by name (``policies/scripted.py``)."""


def is_policy_file(spec: str) -> bool:
    """Whether ``spec`` names a policy file (a ``.zip``) rather than a scripted policy."""
    return str(spec).lower().endswith(".zip")


def make_policy(spec: str, standoff: float | None = None, control_hz: float = 30.0):
    """A policy from its name (:data:`SCRIPTED`) or from a ``.zip`` written by ``cuav train policy``.

    ``standoff`` (m) sets the scripted chasers' held range (their default otherwise); ``control_hz``
    is the env's (:class:`~policies.scripted.RadarCuedSearch` dead-reckons over one step).
    """
    from policies.scripted import HoverAndWatch, ProportionalNavigation, PurePursuit, RadarCuedSearch

    held = {} if standoff is None else {"standoff": standoff}
    if spec == "pure_pursuit":
        return PurePursuit(**held)
    if spec == "proportional_navigation":
        return ProportionalNavigation(**held)
    if spec == "radar_cued_search":
        check_number("control_hz", control_hz, gt=0.0)
        return RadarCuedSearch(chase=PurePursuit(**held), dt=1.0 / control_hz)
    if spec == "hover_and_watch":
        return HoverAndWatch()
    if is_policy_file(spec):
        from policies.rl import load_policy

        return load_policy(Path(spec))
    raise ConfigError("policy", f"{spec!r} is not allowed; give one of {list(SCRIPTED)} or a .zip written by "
                      "`cuav train policy`")
