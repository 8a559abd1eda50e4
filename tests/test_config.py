"""Every bad option gives a ValueError naming the field, the value and what is allowed."""

from __future__ import annotations

import gymnasium as gym
import pytest

import cuav_env  # noqa: F401  (registers the env)
from cuav_env.config import EnvConfig, TargetConfig, load_env_config
from perception.validation import ConfigError

BAD_KWARGS = [
    ({"scenaro": "chase"}, r"scenaro: unknown option \(did you mean 'scenario'\?\)"),
    ({"scenario": "dogfight"}, r"scenario: 'dogfight' is not allowed; choose one of \['chase'"),
    ({"target": {"model": "phantom5"}}, r"target\.model: 'phantom5' is not allowed.*did you mean 'phantom'"),
    ({"target": {"payload": "dangling"}}, r"target\.payload: 'dangling' is not allowed; choose one of \['none', "),
    ({"target": {"payload_color": "mauve"}}, r"target\.payload_color: 'mauve' is not a known colour"),
    ({"target": {"payload_color": [1.2, 0, 0]}}, r"target\.payload_color: .* each in \[0, 1\]"),
    ({"target": {"payload": "attached", "payload_mass": 2.0, "model": "fpv"}},
     r"target\.payload_mass: 2\.0 kg is too heavy for a fpv"),
    ({"target": {"payload_mass": -1}}, r"target\.payload_mass: -1\.0 is out of range; allowed: >= 0"),
    ({"target": "phantom"}, r"target: 'phantom' is not allowed; expected a mapping of TargetConfig fields"),
    ({"target": {"colour": "red"}}, r"target\.colour: unknown option"),
    ({"observer": {"model": "eagle"}}, r"observer\.model: 'eagle' is not allowed"),
    ({"camera": {"width": -5}}, r"camera\.width: -5 is out of range; allowed: >= 16"),
    ({"camera": {"width": 640.5}}, r"camera\.width: 640\.5 is not an integer"),
    ({"camera": {"hfov_deg": 200}}, r"camera\.hfov_deg: 200\.0 is out of range; allowed: > 1\.0 and < 170\.0"),
    ({"camera": {"fps": "fast"}}, r"camera\.fps: 'fast' is not a number"),
    ({"camera": {"tilt_deg": -120}}, r"camera\.tilt_deg: -120\.0 is out of range"),
    ({"camera": {"preset": "gopro"}},
     r"camera\.preset: 'gopro' is not a known preset; choose one of \['flight', 'hd720', 'sim'\]"),
    ({"camera": {"mount": "handheld"}},
     r"camera\.mount: 'handheld' is not allowed; choose one of \['gimbal', 'fixed'\]"),
    ({"perception": "magic"}, r"perception: 'magic' is not allowed; choose one of \['oracle'"),
    ({"render_mode": "human"}, r"render_mode: 'human' is not allowed; choose one of \[None, 'rgb_array'\]"),
    ({"render_size": [640]}, r"render_size: \[640\] has 1 elements; expected 2"),
    ({"control_hz": 35}, r"physics_hz: 240\.0 must be a whole multiple of control_hz \(35\.0\)"),
    ({"attitude_hz": 100}, r"attitude_hz: 100\.0 must divide physics_hz"),
    ({"reward": {"standoff": [40, 15]}}, r"reward\.standoff: \(40\.0, 15\.0\) must be \(min, max\) with min < max"),
    ({"lost_timeout_s": 0}, r"lost_timeout_s: 0\.0 is out of range; allowed: > 0\.0"),
]


@pytest.mark.parametrize("kwargs,message", BAD_KWARGS)
def test_bad_kwarg_is_named_in_a_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig.from_dict(kwargs)


@pytest.mark.parametrize("kwargs,message", BAD_KWARGS[:6])
def test_gym_make_gives_the_same_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("CUAVPursuit-v0", **kwargs)


def test_max_episode_steps_is_checked_by_gym_make():
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make("CUAVPursuit-v0", max_episode_steps=0)


def test_config_round_trips_and_presets():
    cfg = EnvConfig.from_dict({"target": {"model": "mavic", "payload": "hanging", "payload_color": "black"},
                               "camera": {"preset": "flight", "tilt_deg": -10}})
    assert cfg.target.payload_color == (0.06, 0.06, 0.06)
    assert cfg.camera.hfov_deg == 62.7 and cfg.camera.tilt_deg == -10
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    assert TargetConfig(payload_color="orange").payload_color == (1.0, 0.45, 0.05)  # direct construction too
    assert isinstance(ConfigError("a", "b"), ValueError)


def test_yaml_loading_is_safe(tmp_path):
    good = tmp_path / "scenario.yaml"
    good.write_text("scenario: evasive\ntarget:\n  model: fpv\n  payload: attached\n")
    cfg = load_env_config(good, camera={"tilt_deg": 0})
    assert (cfg.scenario, cfg.target.model, cfg.camera.tilt_deg) == ("evasive", "fpv", 0.0)
    evil = tmp_path / "evil.yaml"
    evil.write_text("scenario: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ValueError, match="config: .* is not valid YAML for safe loading"):
        load_env_config(evil)
    with pytest.raises(ValueError, match="config: .* is not a file"):
        load_env_config(tmp_path / "missing.yaml")
