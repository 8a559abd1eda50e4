"""``perception="surrogate"``: the learned models' measured errors drawn around the truth, no pixels.

:class:`SurrogateModels` plugs a range estimator and a payload classifier into the same
:class:`~perception.pipeline.Perception` pipeline the learned mode runs (detector model, angles,
navigation errors, radar and tracker all as they are), but instead of rendering a patch and running
the networks it draws their output from an :class:`~perception.surrogate.ErrorModel` fitted to
what the shipped networks did on held-out data (``scripts/fit_surrogate.py``): the range as the true
camera-to-target distance times ``exp(error)``, P(loaded) from the classifier's distribution for the
target's true label, both at the detection's box width, with errors correlated over frames as
measured. Where the error model has an aim model, the angles are measured where the aim head would put the
target's centre (the true centre plus its drawn offset), as in the learned mode. A false alarm (not
a target) gets the focal-length range of its box, the pipeline's own classical method, the box
centre, and P(loaded) 0.5 (nothing was measured on clutter). Other intruders (``EnvConfig.other_targets``)
are drawn like the target, each from its own type's bins and true label.

The estimator tells it the frame's truth (:meth:`SurrogateModels.begin_frame`) before the pipeline
sees the frame; its draws come from a generator seeded by the env's at reset (without drawing from
the env's), so ``reset(seed=...)`` repeats them and every other draw of the episode (detector,
navigation, radar, target) is the one the learned and classical modes make on that seed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.camera_model import Intrinsics
from perception.distance.classical import ClassicalDistance
from perception.surrogate import ErrorModel, ErrorProcess
from perception.types import Detection, ImagePatch

__all__ = ["DEFAULT_ERROR_MODEL", "SurrogateModels", "independent_stream", "placeholder_patches"]

DEFAULT_ERROR_MODEL = Path(__file__).resolve().parents[1] / "perception" / "weights" / "surrogate.json"
UNKNOWN_PAYLOAD = 0.5


def _integers(value: object) -> list[int]:
    if isinstance(value, dict):
        return [i for v in value.values() for i in _integers(v)]
    return [int(value)] if isinstance(value, int | np.integer) else []


def independent_stream(rng: np.random.Generator) -> np.random.Generator:
    """A generator seeded by ``rng``'s current state, leaving ``rng`` as it was."""
    words = _integers(rng.bit_generator.state)
    return np.random.default_rng(np.random.SeedSequence(words))


def placeholder_patches(detections: list[Detection]) -> list[ImagePatch]:
    """One 1x1 black patch at each box's centre: the pipeline hands a patch to the payload
    classifier, and the surrogate one reads only the box it carries."""
    out = []
    for det in detections:
        cx, cy = det.center
        out.append(ImagePatch(np.zeros((1, 1, 3), dtype=np.uint8), float(np.floor(cx)), float(np.floor(cy)), det.box))
    return out


@dataclass(frozen=True)
class _FrameTruth:
    t: float
    detections: list[Detection]
    truths: dict[int, tuple[float, tuple[float, float] | None]]  # truth_id -> (range, centre px or None)


class _TargetDraws:
    """One target's error model (its drone type's bins), true label, correlated error processes and stream."""

    def __init__(self, model: ErrorModel, loaded: bool):
        self.model = model
        self.loaded = bool(loaded)
        dt = model.frame_interval_s
        self.range_errors = ErrorProcess(model.range_correlation, dt)
        self.payload_errors = ErrorProcess(model.payload_correlation, dt)
        aim = model.aim_correlation
        self.aim_errors = (ErrorProcess(aim, dt), ErrorProcess(aim, dt)) if aim is not None else None
        self.rng = np.random.default_rng(0)

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        for proc in (self.range_errors, self.payload_errors, *(self.aim_errors or ())):
            proc.reset()


class _Distance:
    def __init__(self, owner: SurrogateModels):
        self._owner = owner

    def estimate(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics) -> tuple[float, float]:
        return self._owner.range_for(det, intr)


class _AimingDistance(_Distance):
    def estimate_aimed(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics
                       ) -> tuple[float, float, tuple[float, float]]:
        return (*self._owner.range_for(det, intr), self._owner.aim_for(det))


class _Payload:
    def __init__(self, owner: SurrogateModels):
        self._owner = owner

    def prob_loaded(self, crop: ImagePatch) -> float:
        return self._owner.prob_for(crop)


class SurrogateModels:
    """A :class:`~perception.pipeline.DistanceEstimator` (``.distance``, aiming where the error model
    has an aim model) and a :class:`~perception.pipeline.PayloadClassifier` (``.payload``) drawn from
    ``model`` (its bins for ``drone_type`` where it has them) around the truth of target ``target_id``,
    which is ``loaded`` or not. ``others``: (truth_id, loaded, drone_type) of other intruders, drawn the same
    way from their own type's bins and label, each from a stream of its own (the target's draws are those of
    the same seed without them)."""

    def __init__(self, model: ErrorModel | str | Path | None, loaded: bool, target_id: int,
                 drone_type: str | None = None, fallback: ClassicalDistance | None = None,
                 others: Sequence[tuple[int, bool, str | None]] = ()):
        base = model if isinstance(model, ErrorModel) else ErrorModel.load(model or DEFAULT_ERROR_MODEL)
        self.model = base.for_type(drone_type)
        self.loaded = bool(loaded)
        self.target_id = int(target_id)
        self._draws = {self.target_id: _TargetDraws(self.model, loaded)}
        for truth_id, other_loaded, other_type in others:
            if int(truth_id) in self._draws:
                raise ValueError(f"others: truth_id {truth_id!r} is not allowed twice (the target's is {target_id})")
            self._draws[int(truth_id)] = _TargetDraws(base.for_type(other_type), other_loaded)
        self.fallback = fallback if fallback is not None else ClassicalDistance()
        self.distance = _AimingDistance(self) if self.model.has_aim else _Distance(self)
        self.payload = _Payload(self)
        self._frame: _FrameTruth | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """New episode: the error streams start afresh, drawn from a generator seeded by ``rng``'s state
        without drawing from ``rng`` itself, so that the env's own draws (detector, navigation, radar,
        the target's manoeuvres) stay those of the other perception modes on the same seed."""
        stream = independent_stream(rng)
        self._draws[self.target_id].reset(stream)
        others = [k for k in self._draws if k != self.target_id]
        for k, child in zip(others, stream.spawn(len(others)) if others else [], strict=True):
            self._draws[k].reset(child)  # spawning draws nothing from the target's stream
        self._frame = None

    @property
    def rng(self) -> np.random.Generator:
        """The target's error stream."""
        return self._draws[self.target_id].rng

    def begin_frame(self, t: float, true_range_m: float, detections: list[Detection],
                    true_centre_px: tuple[float, float] | None = None,
                    others: Mapping[int, tuple[float, tuple[float, float] | None]] | None = None) -> None:
        """The truth of the frame stamped ``t`` whose ``detections`` the pipeline is about to get:
        the camera-to-target range and where the target's centre images (None: out of the image); ``others``
        the same for other intruders by truth id."""
        def centre_of(c: tuple[float, float] | None) -> tuple[float, float] | None:
            return None if c is None else (float(c[0]), float(c[1]))

        truths = {self.target_id: (float(true_range_m), centre_of(true_centre_px))}
        for k, (r, c) in (others or {}).items():
            if int(k) in self._draws:
                truths[int(k)] = (float(r), centre_of(c))
        self._frame = _FrameTruth(float(t), list(detections), truths)

    def _truth_of(self, det: Detection) -> tuple[_TargetDraws, float, tuple[float, float] | None, float] | None:
        """(draws, range, centre, time) when ``det`` is a modelled target's detection in the frame, else None."""
        f = self._frame
        if f is None or det.t != f.t or det.truth_id not in f.truths:
            return None
        r, c = f.truths[det.truth_id]
        return self._draws[det.truth_id], r, c, f.t

    def range_for(self, det: Detection, intr: Intrinsics) -> tuple[float, float]:
        """Range and its 1-sigma (m): drawn around the truth for a modelled target, focal-length otherwise."""
        hit = self._truth_of(det)
        if hit is None:
            return self.fallback.estimate(det, None, intr)
        draws, r, _, t = hit
        d = r * float(np.exp(draws.model.log_ratio(det.width, draws.range_errors.draw(t, draws.rng))))
        return d, d * draws.model.sigma_log(det.width)

    def prob_for(self, crop: ImagePatch) -> float:
        """P(loaded) for the detection whose box ``crop`` carries."""
        dets = self._frame.detections if self._frame is not None else []
        det = next((d for d in dets if d.box == crop.box), None)
        hit = self._truth_of(det) if det is not None else None
        if hit is None:
            return UNKNOWN_PAYLOAD
        draws, _, _, t = hit
        return draws.model.prob_loaded(det.width, draws.loaded, draws.payload_errors.draw(t, draws.rng))

    def aim_for(self, det: Detection) -> tuple[float, float]:
        """Where the angles are measured: the true centre plus the aim head's drawn offset for a modelled
        target, the box centre otherwise (or when the centre is not known)."""
        hit = self._truth_of(det)
        if hit is None or hit[2] is None or hit[0].aim_errors is None:
            return det.center
        draws, _, centre, t = hit
        du, dv = draws.model.aim_offset(det.width, *(proc.draw(t, draws.rng) for proc in draws.aim_errors))
        return centre[0] + du, centre[1] + dv
