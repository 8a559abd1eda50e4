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
the target) gets the focal-length range of its box, the pipeline's own classical method, the box
centre, and P(loaded) 0.5 (nothing was measured on clutter).

The estimator tells it the frame's truth (:meth:`SurrogateModels.begin_frame`) before the pipeline
sees the frame; its draws come from a generator seeded by the env's at reset (without drawing from
the env's), so ``reset(seed=...)`` repeats them and every other draw of the episode (detector,
navigation, radar, target) is the one the learned and classical modes make on that seed.
"""

from __future__ import annotations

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
    range_m: float
    detections: list[Detection]
    centre_px: tuple[float, float] | None  # where the target's centre images (None: not known)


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
    which is ``loaded`` or not."""

    def __init__(self, model: ErrorModel | str | Path | None, loaded: bool, target_id: int,
                 drone_type: str | None = None, fallback: ClassicalDistance | None = None):
        model = model if isinstance(model, ErrorModel) else ErrorModel.load(model or DEFAULT_ERROR_MODEL)
        self.model = model.for_type(drone_type)
        self.loaded = bool(loaded)
        self.target_id = int(target_id)
        self.fallback = fallback if fallback is not None else ClassicalDistance()
        self.distance = _AimingDistance(self) if self.model.has_aim else _Distance(self)
        self.payload = _Payload(self)
        dt = self.model.frame_interval_s
        self._range_errors = ErrorProcess(self.model.range_correlation, dt)
        self._payload_errors = ErrorProcess(self.model.payload_correlation, dt)
        aim = self.model.aim_correlation
        self._aim_errors = (ErrorProcess(aim, dt), ErrorProcess(aim, dt)) if aim is not None else None
        self.rng = np.random.default_rng(0)  # replaced by the env's generator at reset
        self._frame: _FrameTruth | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """New episode: the error streams start afresh, drawn from a generator seeded by ``rng``'s state
        without drawing from ``rng`` itself, so that the env's own draws (detector, navigation, radar,
        the target's manoeuvres) stay those of the other perception modes on the same seed."""
        self.rng = independent_stream(rng)
        for proc in (self._range_errors, self._payload_errors, *(self._aim_errors or ())):
            proc.reset()
        self._frame = None

    def begin_frame(self, t: float, true_range_m: float, detections: list[Detection],
                    true_centre_px: tuple[float, float] | None = None) -> None:
        """The truth of the frame stamped ``t`` whose ``detections`` the pipeline is about to get:
        the camera-to-target range and where the target's centre images (None: out of the image)."""
        centre = None if true_centre_px is None else (float(true_centre_px[0]), float(true_centre_px[1]))
        self._frame = _FrameTruth(float(t), float(true_range_m), list(detections), centre)

    def _truth_of(self, det: Detection) -> _FrameTruth | None:
        """The frame's truth when ``det`` is the target's detection in it, else None."""
        f = self._frame
        return f if f is not None and det.truth_id == self.target_id and det.t == f.t else None

    def range_for(self, det: Detection, intr: Intrinsics) -> tuple[float, float]:
        """Range and its 1-sigma (m): drawn around the truth for the target, focal-length otherwise."""
        f = self._truth_of(det)
        if f is None:
            return self.fallback.estimate(det, None, intr)
        d = f.range_m * float(np.exp(self.model.log_ratio(det.width, self._range_errors.draw(f.t, self.rng))))
        return d, d * self.model.sigma_log(det.width)

    def prob_for(self, crop: ImagePatch) -> float:
        """P(loaded) for the detection whose box ``crop`` carries."""
        dets = self._frame.detections if self._frame is not None else []
        det = next((d for d in dets if d.box == crop.box), None)
        f = self._truth_of(det) if det is not None else None
        if f is None:
            return UNKNOWN_PAYLOAD
        return self.model.prob_loaded(det.width, self.loaded, self._payload_errors.draw(f.t, self.rng))

    def aim_for(self, det: Detection) -> tuple[float, float]:
        """Where the angles are measured: the true centre plus the aim head's drawn offset for the
        target, the box centre otherwise (or when the centre is not known)."""
        f = self._truth_of(det)
        if f is None or f.centre_px is None or self._aim_errors is None:
            return det.center
        du, dv = self.model.aim_offset(det.width, *(proc.draw(f.t, self.rng) for proc in self._aim_errors))
        return f.centre_px[0] + du, f.centre_px[1] + dv
