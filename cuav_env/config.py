"""User-facing configuration of the simulator: frozen dataclasses built from kwargs/YAML.

Every env kwarg maps to one of these; a bad name or value raises
:class:`perception.validation.ConfigError` (a ``ValueError``) naming the field by its dotted
path (``target.payload``), the value, and what is allowed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cuav_env.camera_config import CameraConfig, GroundCameraConfig
from cuav_env.drones.catalog import DRONES, TARGET_MODELS
from cuav_env.scenarios.presets import SCENARIOS
from cuav_env.sensors.detector import DetectorConfig
from cuav_env.sensors.radar import RadarConfig
from perception.validation import Config, ConfigError, option

NAMED_COLORS: dict[str, tuple[float, float, float]] = {
    "black": (0.06, 0.06, 0.06),
    "orange": (1.0, 0.45, 0.05),
    "grey": (0.5, 0.5, 0.52),
    "gray": (0.5, 0.5, 0.52),
    "white": (0.92, 0.92, 0.92),
    "red": (0.8, 0.08, 0.08),
    "green": (0.1, 0.55, 0.15),
    "blue": (0.1, 0.25, 0.8),
    "yellow": (0.95, 0.85, 0.1),
    "brown": (0.45, 0.3, 0.15),
    "purple": (0.45, 0.15, 0.6),
    "teal": (0.05, 0.5, 0.5),
}
PAYLOAD_KINDS = ("none", "attached", "hanging")
WEATHERS = ("clear", "sunny", "rainy", "snowy", "foggy")
WORLDS = ("flat", "blocks", "landscape", "citypark")
SENSOR_PRESETS = ("ideal", "default", "poor")
OBS_MODES = ("vector", "image", "dict")


def choice_list(allowed: tuple[str, ...]):
    """A converter accepting one name or a list of names from ``allowed`` -> tuple of names.

    A list means: draw one per episode with the env's seeded generator.
    """

    def convert(field: str, value: Any) -> tuple[str, ...]:
        names = (value,) if isinstance(value, str) else value
        if not isinstance(names, list | tuple) or not names:
            raise ConfigError(field, f"{value!r} is not allowed; give one of {list(allowed)} or a non-empty list")
        for name in names:
            if name not in allowed:
                raise ConfigError(field, f"{name!r} is not allowed; choose from {list(allowed)}")
        return tuple(names)

    return convert


def to_rgb(field: str, value: Any) -> tuple[float, float, float]:
    """A colour given as a name from :data:`NAMED_COLORS` or three floats in [0, 1]."""
    if isinstance(value, str):
        if value.lower() not in NAMED_COLORS:
            raise ConfigError(field, f"{value!r} is not a known colour; use one of {sorted(NAMED_COLORS)} "
                                     "or [r, g, b] with each in [0, 1]")
        return NAMED_COLORS[value.lower()]
    try:
        rgb = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"{value!r} is not a colour; use a name or [r, g, b] in [0, 1]") from None
    if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
        raise ConfigError(field, f"{value!r} is not a colour; use a name or [r, g, b] with each in [0, 1]")
    return rgb  # type: ignore[return-value]


def _optional_config(cls: type[Config], what: str) -> Any:
    """A converter: None (no such sensor), a preset name, a mapping of ``cls`` fields, or a ``cls`` -> the config."""
    def convert(field: str, value: Any) -> Any:
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, str):
            return cls.preset(value, field=field)
        if isinstance(value, Mapping):
            return cls.from_dict(value, path=field)
        raise ConfigError(field, f"{value!r} is not allowed; give a preset name {sorted(cls.PRESETS)}, a mapping "
                                 f"of {cls.__name__} fields, or None (no {what})")
    return convert


# None (no radar), a preset name, a mapping of RadarConfig fields, or a RadarConfig -> the config
to_radar = _optional_config(RadarConfig, "radar")


def to_detectors(field: str, value: Any) -> tuple[DetectorConfig, ...]:
    """One detector spec or a list of them (preset name, mapping, or DetectorConfig) -> configs."""
    items = value if isinstance(value, list | tuple) else (value,)
    if not items:
        raise ConfigError(field, "[] is not allowed; give a preset name, a mapping or a non-empty list")
    return _config_items(field, items, isinstance(value, list | tuple), DetectorConfig,
                         lambda name, where: DetectorConfig.preset(name, field=where),
                         f"a preset name {sorted(DetectorConfig.PRESETS)}")


def _config_items(field: str, items: Any, indexed: bool, cls: type[Config], by_name: Callable[[str, str], Any],
                  names: str) -> tuple:
    """Each item a ``cls``, a name (``by_name(name, where)`` makes it) or a mapping of ``cls`` fields."""
    out = []
    for k, item in enumerate(items):
        where = f"{field}[{k}]" if indexed else field
        if isinstance(item, cls):
            out.append(item)
        elif isinstance(item, str):
            out.append(by_name(item, where))
        elif isinstance(item, Mapping):
            out.append(cls.from_dict(item, path=where))
        else:
            raise ConfigError(where, f"{item!r} is not allowed; give {names} or a mapping of {cls.__name__} fields")
    return tuple(out)


@dataclass(frozen=True)
class TargetConfig(Config):
    """The intruder: airframe, payload and how it flies."""

    model: str = option("phantom", choices=TARGET_MODELS, doc="drone type")
    payload: str = option("none", choices=PAYLOAD_KINDS, doc="none | attached box | hanging box on a tether")
    payload_color: tuple[float, float, float] = option("orange", convert=to_rgb, doc="name or RGB in [0, 1]")
    payload_size: tuple[float, float, float] = option((0.078, 0.09, 0.15), gt=0.0, le=1.0,
                                                       doc="box x, y, z (m); default = the real test payload")
    payload_mass: float = option(0.3, ge=0.0, le=5.0, doc="kg")
    tether_length: float = option(0.6, gt=0.05, le=5.0, doc="m, hanging payload only")
    speed: float = option(6.0, gt=0.0, le=40.0, doc="cruise speed of the behaviour (m/s)")
    flight_plan: str | None = option(None, doc="a flight_plan.txt (SPEC §6): the target flies one of its curves "
                                     "from its first point instead of the scenario's behaviour and start")
    flight_plan_curve: int = option(1, doc="the curve id of flight_plan the target flies")

    def validate(self) -> None:
        if self.flight_plan is None and self.flight_plan_curve != 1:
            raise ConfigError("flight_plan_curve", f"{self.flight_plan_curve!r} given without a flight_plan; "
                              "name the file too")
        if self.flight_plan is not None:
            from cuav_env.scenarios.flight_plan import read_flight_plan

            read_flight_plan(self.flight_plan).curve(self.flight_plan_curve)  # the file and curve are usable
        spec = DRONES[self.model]
        if self.payload != "none":
            total = spec.mass + self.payload_mass
            if spec.max_thrust < 1.3 * total * 9.81:
                raise ConfigError("payload_mass", f"{self.payload_mass!r} kg is too heavy for a {self.model} "
                                  f"(max thrust {spec.max_thrust:.1f} N); allowed: up to "
                                  f"{spec.max_thrust / (1.3 * 9.81) - spec.mass:.2f} kg")


@dataclass(frozen=True)
class ObserverConfig(Config):
    """The chasing drone that carries the camera."""

    model: str = option("observer", choices=tuple(DRONES), doc="airframe of the observer")
    start_altitude: float = option(30.0, ge=2.0, le=500.0, doc="m above ground at reset")


to_ground_camera = _optional_config(GroundCameraConfig, "ground camera")

MAX_OTHER_TARGETS = 9
"""Most other intruders an env flies beside its target (SPEC's S4 has five targets in all)."""


def to_other_targets(field: str, value: Any) -> tuple[TargetConfig, ...]:
    """Other intruders: a list of TargetConfig, mappings of its fields, or drone type names."""
    if value is None:
        return ()
    if isinstance(value, str | Mapping | TargetConfig) or not isinstance(value, list | tuple):
        raise ConfigError(field, f"{value!r} is not allowed; give a list of drone type names "
                                 f"{list(TARGET_MODELS)} or of mappings of TargetConfig fields")
    if len(value) > MAX_OTHER_TARGETS:
        raise ConfigError(field, f"{len(value)} targets are not allowed; at most {MAX_OTHER_TARGETS}")
    return _config_items(field, value, True, TargetConfig,
                         lambda name, where: TargetConfig.from_dict({"model": name}, path=where),
                         f"a drone type name {list(TARGET_MODELS)}")


@dataclass(frozen=True)
class RewardConfig(Config):
    """Weights of the pursuit reward (see the README's "Reward" section)."""

    standoff: tuple[float, float] = option((15.0, 40.0), ge=0.0, le=1000.0, doc="wanted range band (m)")
    range_scale: float = option(10.0, gt=0.0, doc="m outside the band at which the range term is 1/e")
    w_view: float = option(1.0, ge=0.0, doc="weight of target-in-view and centring")
    w_range: float = option(1.0, ge=0.0, doc="weight of the range term")
    w_smooth: float = option(0.1, ge=0.0, doc="weight of the action-change penalty")
    crash_penalty: float = option(100.0, ge=0.0, doc="paid once when the observer crashes")

    def validate(self) -> None:
        lo, hi = self.standoff
        if lo >= hi:
            raise ConfigError("standoff", f"{self.standoff!r} must be (min, max) with min < max")


@dataclass(frozen=True)
class EnvConfig(Config):
    """Everything ``gym.make("CUAVPursuit-v0", **kwargs)`` accepts."""

    scenario: str = option("chase", choices=tuple(SCENARIOS), doc="cuav_env/scenarios/presets.py")
    world: tuple[str, ...] = option(("flat",), convert=choice_list(WORLDS),
                                    doc="scene (cuav_env/worlds): flat | blocks | landscape | citypark, or a list "
                                        "to draw one per episode (each is built once, on first use)")
    target: TargetConfig = option(default_factory=TargetConfig)
    other_targets: tuple[TargetConfig, ...] = option(
        (), convert=to_other_targets,
        doc="other intruders flying in the same world (drone type names or mappings of TargetConfig fields): "
            "each flies the scenario's behaviour from its own start (or its flight_plan curve), is seen by "
            "every sensor, and is not the one the observer is sent after")
    designate_target: bool = option(True, doc="with other_targets: at each reset the pipeline is told where the "
                                              "target is (the operator's designation), and reports the track "
                                              "nearest to it from then on (perception/pipeline/selection.py); "
                                              "False: it reports the track it has seen most, whichever intruder")
    designation_std: tuple[float, float] = option(
        (0.0, 0.0), ge=0.0, le=1000.0, length=2,
        doc="σ per axis of the designation's position (m) and velocity (m/s) errors, drawn once per episode (an "
            "operator's hand-off from a radar track or another sensor); (0, 0): the designation is exact")
    observer: ObserverConfig = option(default_factory=ObserverConfig)
    camera: CameraConfig = option(default_factory=CameraConfig)
    reward: RewardConfig = option(default_factory=RewardConfig)
    weather: tuple[str, ...] = option(("sunny",), convert=choice_list(WEATHERS),
                                      doc="weather preset, or a list to draw one per episode")
    sensor: str = option("default", choices=SENSOR_PRESETS, doc="camera sensor effects: noise, JPEG")
    shadows: bool = option(False, doc="TinyRenderer shadows (slower; ROI renders then differ from full-frame crops)")
    obs_mode: str = option("vector", choices=OBS_MODES,
                           doc="vector; image (low-res onboard RGB); dict (vector + target crop)")
    image_size: tuple[int, int] = option((128, 72), ge=36, le=1920, doc="obs_mode=image: width, height (px)")
    crop_size: int = option(64, ge=16, le=512, doc="obs_mode=dict: side of the square target crop (px; SB3's "
                            "default image extractor, NatureCNN, needs >= 36: smaller crops need your own)")
    perception: str = option("oracle", choices=("oracle", "classical", "learned", "surrogate"),
                             doc="oracle = truth; classical = detector model + focal-length range + tracker "
                                 "(cuav_env/sensing.py); learned = the same with the trained CNNs; surrogate = "
                                 "the same with the CNNs' measured errors drawn around the truth (no rendering)")
    payload_weights: str | None = option(None, doc="learned mode: payload checkpoint (default: shipped)")
    distance_weights: str | None = option(None, doc="learned mode: distance checkpoint (default: shipped)")
    surrogate_model: str | None = option(None, doc="surrogate mode: error model JSON (default: shipped "
                                         "perception/weights/surrogate.json, fitted by scripts/fit_surrogate.py)")
    range_error: str = option("white", choices=("white", "correlated"),
                              doc="learned/surrogate modes: how the tracker books the learned range's error: "
                                  "'white' (fresh every frame) or 'correlated' (the share that persists over "
                                  "frames, fitted in the error model, as a consider state per track)")
    navigation: str = option("consumer", choices=("ideal", "rtk", "consumer"),
                             doc="observer GNSS/attitude preset (cuav_env/sensors/gnss_imu.py), non-oracle modes")
    detector: tuple[DetectorConfig, ...] = option(("default",), convert=to_detectors,
                                                 doc="detector model (cuav_env/sensors/detector.py): a preset "
                                                     "name, a mapping of its fields, or a list (one drawn per "
                                                     "episode); non-oracle modes")
    radar: RadarConfig | None = option("default", convert=to_radar,
                                       doc="ground radar (cuav_env/sensors/radar.py): a preset name ('default', "
                                           "'perfect'), a mapping of RadarConfig fields, or None (no radar)")
    ground_camera: GroundCameraConfig | None = option(
        None, convert=to_ground_camera,
        doc="ground pan-tilt camera beside the radar (cuav_env/sensors/ground_camera.py): a preset name "
            "('default', 'wide', 'perfect'), a mapping of GroundCameraConfig fields, or None (none); sensor "
            "perception modes only")
    render_mode: str | None = option(None, choices=(None, "rgb_array"))
    render_view: str = option("onboard", choices=("onboard", "chase"))
    render_size: tuple[int, int] = option((640, 360), ge=16, le=4096, doc="render() width, height (px)")
    control_hz: float = option(30.0, ge=5.0, le=240.0, doc="env steps per simulated second")
    physics_hz: float = option(240.0, ge=60.0, le=2000.0, doc="physics steps per simulated second")
    attitude_hz: float = option(120.0, ge=30.0, le=2000.0, doc="rate of the attitude and body-rate loops")
    lost_timeout_s: float | None = option(None, gt=0.0, doc="terminate when the target has not been seen (oracle: in "
                                          "the image; other modes: detected) this long (s)")
    keep_clear_m: float | None = option(None, gt=0.0, le=100.0,
                                        doc="the autopilot keeps this far from every other drone the observer knows "
                                            "of (its pipeline's other confirmed tracks; oracle: the other intruders; "
                                            "in a team also the other observers), changing the policy's velocity "
                                            "(cuav_env/envs/keep_clear.py); None: it flies what the policy commands")

    def validate(self) -> None:
        if self.range_error != "white" and self.perception not in ("learned", "surrogate"):
            raise ConfigError("range_error", f"{self.range_error!r} is not allowed with perception="
                              f"{self.perception!r}; only the learned range ('learned', 'surrogate') has a "
                              "fitted correlation")
        for name in ("payload_weights", "distance_weights"):
            if getattr(self, name) is not None and self.perception != "learned":
                raise ConfigError(name, f"{getattr(self, name)!r} is not allowed with perception="
                                  f"{self.perception!r}; only perception='learned' runs the learned models")
        if any(self.designation_std) and (not self.designate_target or self.perception == "oracle"):
            why = "designate_target=False" if not self.designate_target else "perception='oracle' (no sensors)"
            raise ConfigError("designation_std", f"{tuple(self.designation_std)!r} is not allowed with {why}: "
                                                 "there is no designation to be off; give (0, 0)")
        if self.ground_camera is not None and self.perception == "oracle":
            raise ConfigError("ground_camera", "a ground camera is not allowed with perception='oracle', which reads "
                                               "no sensor; choose 'classical', 'learned' or 'surrogate'")
        if self.ground_camera is not None and self.ground_camera.fps > self.control_hz:
            raise ConfigError("ground_camera.fps", f"{self.ground_camera.fps!r} is not allowed with control_hz "
                                                   f"{self.control_hz!r}; frames come at control steps: expected <= "
                                                   "control_hz")
        plans = [(self.target.flight_plan, self.target.flight_plan_curve)]
        for k, tc in enumerate(self.other_targets):
            if tc.flight_plan is not None and (tc.flight_plan, tc.flight_plan_curve) in plans:
                raise ConfigError(f"other_targets[{k}].flight_plan_curve", f"{tc.flight_plan_curve!r} is not allowed: "
                                  "the target or an earlier intruder flies that curve of that file (they would start "
                                  "inside each other); give each its own curve")
            plans.append((tc.flight_plan, tc.flight_plan_curve))
        if self.surrogate_model is not None and self.perception != "surrogate":
            raise ConfigError("surrogate_model", f"{self.surrogate_model!r} is not allowed with perception="
                              f"{self.perception!r}; only perception='surrogate' draws from an error model")
        substeps = self.physics_hz / self.control_hz
        if abs(substeps - round(substeps)) > 1e-9:
            raise ConfigError("physics_hz", f"{self.physics_hz!r} must be a whole multiple of control_hz "
                              f"({self.control_hz!r})")
        ratio = self.physics_hz / self.attitude_hz
        if abs(ratio - round(ratio)) > 1e-9 or self.attitude_hz > self.physics_hz:
            raise ConfigError("attitude_hz", f"{self.attitude_hz!r} must divide physics_hz ({self.physics_hz!r})")

    @property
    def substeps(self) -> int:
        """Physics steps per env step."""
        return round(self.physics_hz / self.control_hz)

    def steps_in(self, seconds: float) -> int:
        """Control steps in ``seconds`` of flight (at least one)."""
        return max(1, int(round(seconds * self.control_hz)))


def _files_from(options: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``options`` read from a YAML file in ``folder``, with its relative file paths (weights, the
    target's flight plan) taken from that folder, as a config file's own paths are meant."""
    def resolve(value: Any) -> Any:
        return str(folder / value) if isinstance(value, str) and value and not Path(value).is_absolute() else value

    out = dict(options)
    for name in ("payload_weights", "distance_weights", "surrogate_model"):
        if name in out:
            out[name] = resolve(out[name])
    def with_plan(target: Any) -> Any:
        if isinstance(target, Mapping) and "flight_plan" in target:
            return {**target, "flight_plan": resolve(target["flight_plan"])}
        return target

    if "target" in out:
        out["target"] = with_plan(out["target"])
    if isinstance(out.get("other_targets"), list | tuple):
        out["other_targets"] = [with_plan(item) for item in out["other_targets"]]
    return out


def load_env_config(source: str | Path | Mapping[str, Any] | None = None, **overrides: Any) -> EnvConfig:
    """An :class:`EnvConfig` from a YAML file, a mapping, or kwargs (kwargs win; a mapping kwarg
    such as ``target={"model": "fpv"}`` is merged into the source's mapping of that name).

    YAML is read with ``yaml.safe_load``: loading a scenario file never executes code. Relative file
    paths in a YAML file (``payload_weights``, ``distance_weights``, a target's ``flight_plan``) are taken
    from the file's folder.
    """
    data: dict[str, Any] = {}
    if isinstance(source, str | Path):
        path = Path(source)
        if not path.is_file():
            raise ConfigError("config", f"{str(path)!r} is not a file")
        try:
            loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError as err:
            raise ConfigError("config", f"{str(path)!r} is not valid YAML for safe loading: {err}") from None
        except UnicodeDecodeError as err:
            raise ConfigError("config", f"{str(path)!r} is not UTF-8 text ({err.reason} at byte {err.start})") from None
        if not isinstance(loaded, dict):
            raise ConfigError("config", f"{str(path)!r} does not hold a mapping of options")
        data.update(_files_from(loaded, path.parent))
    elif isinstance(source, Mapping):
        data.update(source)
    elif source is not None:
        raise ConfigError("config", f"{source!r} is not a path or a mapping")
    for key, value in overrides.items():
        base = data.get(key)
        data[key] = {**base, **value} if isinstance(base, Mapping) and isinstance(value, Mapping) else value
    return EnvConfig.from_dict(data)
