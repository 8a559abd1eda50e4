"""Classical distance from the box width: the published focal-length method (SPEC §3).

**The published method.** Calibrate a focal length from one reference image: an object of real
width ``W_r`` at known distance ``D_r`` spans ``P_r`` pixels, so ``f = P_r·D_r / W_r``
(:func:`focal_from_reference`). A test box ``P`` pixels wide then lies at ``D = W·f / P``
(:func:`distance_from_width`).

**The same thing from the intrinsics.** With a calibrated pinhole camera ``f`` *is* ``fx``
(:attr:`perception.camera_model.Intrinsics.fx`): ``D ≈ W·fx / P``. That is the depth along the
optical axis for a box at the image centre. Off the axis a box of the same object is wider (the
pinhole stretches the image by 1/cos² of the angle), so a box at the edge of an 82° frame reads
~25 % short. :func:`distance_from_box` (method ``"pinhole"``, the default) uses the angle the
box's left and right edges subtend at the camera, ``θ``, and ``D = W / (2·tan(θ/2))``: exact for
an object of width ``W`` seen perpendicular to the line of sight anywhere in the image, and equal
to ``W·fx/P`` at the centre.

**Which real width.** A real observer does not know the intruder's type, so ``W`` is an
*assumption*: ``real_width_m`` (default 0.5 m). It is the mean horizontal extent of the box that a
drone of 0.35 m motor-to-motor diagonal with its propellers shows at level flight over all yaw
angles (measured in this simulator from the segmentation mask: DJI Phantom 0.49 m, DJI Mavic
0.47 m). For the other catalogue types the assumption biases every range by
``W_assumed / W_true − 1``:

=========== ===================== ======================
type         mean seen width (m)   range bias at 0.5 m
=========== ===================== ======================
phantom      0.49 (0.35–0.57)      +3 %
mavic        0.47 (0.33–0.56)      +7 %
quadrotor    0.57 (0.46–0.69)      −12 %
inspire      0.81 (0.64–0.95)      −38 %
fpv          0.32 (0.27–0.37)      +56 %
=========== ===================== ======================

**Where it breaks.** The horizontal box is the drone's width only when the drone is level and
the width does not depend on the view. Yaw turns an X-frame of diagonal ``d`` with rotors of
diameter ``p`` from ``d/√2 + p`` (arms at ±45° to the line of sight) to ``d + p`` (an arm across
the line of sight): ±15–25 % for the types above (the ranges in brackets), see
:func:`x_frame_width`. Roll tilts the rotor plane so the box gets narrower by ~cos(roll) while
its height grows; pitch barely changes the width. A box cut by the image border is not the
drone's width at all (its range is then given an uninformative σ). A rotated box from
threshold → largest connected component helps on plain backgrounds (SPEC §3); it is not done here.

**Uncertainty.** A box-width error ``σ_P`` gives ``σ_D ≈ D·σ_P / P``; since ``P ∝ 1/D`` a fixed
pixel error gives ``σ_D ∝ D²`` (1 px on a 0.5 m drone at 100 m, P ≈ 5.5 px: σ_D ≈ 18 m). The
model (:func:`range_sigma`) combines, in quadrature, a fixed pixel error (``box_abs_std_px``), a
relative box error (``box_rel_std``, detector jitter) and the width assumption
(``width_rel_std``: yaw and type spread), so the tracker's R is honest. The width term is a bias
for one target: it does not average out over the frames a tracker fuses. A tracker fusing 30
camera ranges per second with 5 radar ranges would treat the shared width error as independent and
pull the track most of the way to the biased camera range; :class:`perception.pipeline.Perception`
therefore inflates the camera range σ of radar-supported tracks (``radar_range_priority``), and
``width_inflation`` here inflates the width term for every use. Estimating the target's true width
from radar-ranged frames (the published one-reference calibration, done online) would remove the
bias; it is not done here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.camera_model import Intrinsics
from perception.types import Box, Detection, ImagePatch
from perception.validation import Config, ConfigError, is_finite_number, option

__all__ = [
    "ClassicalDistance",
    "ClassicalDistanceConfig",
    "angular_width",
    "distance_from_box",
    "distance_from_width",
    "focal_from_reference",
    "range_sigma",
    "x_frame_width",
]


def _positive(name: str, value: float) -> float:
    if not is_finite_number(value) or not value > 0:
        raise ValueError(f"{name}: {value!r} is not allowed; expected a finite number > 0")
    return float(value)


def focal_from_reference(width_px: float, distance_m: float, real_width_m: float) -> float:
    """Published calibration: f = P_r·D_r / W_r (px) from one reference box of ``width_px`` at ``distance_m``."""
    return _positive("width_px", width_px) * _positive("distance_m", distance_m) / _positive(
        "real_width_m", real_width_m
    )


def distance_from_width(width_px: float, real_width_m: float, focal_px: float) -> float:
    """Published distance D = W·f / P (m) for a box ``width_px`` wide of an object ``real_width_m`` wide."""
    return _positive("real_width_m", real_width_m) * _positive("focal_px", focal_px) / _positive(
        "width_px", width_px
    )


def _check_box(box: Box) -> tuple[float, float, float, float]:
    if len(box) != 4 or not all(isinstance(v, int | float | np.floating) and math.isfinite(v) for v in box):
        raise ValueError(f"box: {box!r} is not allowed; expected four finite numbers (x0, y0, x1, y1)")
    x0, y0, x1, y1 = (float(v) for v in box)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"box: {box!r} is not allowed; expected x0 < x1 and y0 < y1")
    return x0, y0, x1, y1


def angular_width(box: Box, intr: Intrinsics) -> float:
    """Angle (rad) between the camera rays through the middles of the box's left and right edges."""
    x0, y0, x1, y1 = _check_box(box)
    y = (0.5 * (y0 + y1) - intr.cy) / intr.fy
    a = np.array([(x0 - intr.cx) / intr.fx, y, 1.0])
    b = np.array([(x1 - intr.cx) / intr.fx, y, 1.0])
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


def distance_from_box(box: Box, real_width_m: float, intr: Intrinsics) -> float:
    """Exact pinhole range (m) to an object ``real_width_m`` wide whose box is ``box``: W / (2·tan(θ/2))."""
    theta = angular_width(box, intr)
    return _positive("real_width_m", real_width_m) / (2.0 * math.tan(0.5 * theta))


def x_frame_width(diagonal_m: float, rotor_diameter_m: float, yaw_rad: float) -> float:
    """Horizontal extent (m) of a level X-frame quadrotor seen side-on at relative yaw ``yaw_rad``.

    Motors sit at ±45°, ±135° on a circle of diameter ``diagonal_m``; the extent across the line
    of sight is ``d·max(|sin(ψ+45°)|, |cos(ψ+45°)|) + p``: ``d/√2 + p`` at ψ = 0, ``d + p`` at 45°.
    """
    d, p = _positive("diagonal_m", diagonal_m), _positive("rotor_diameter_m", rotor_diameter_m)
    a = yaw_rad + math.pi / 4
    return d * max(abs(math.sin(a)), abs(math.cos(a))) + p


@dataclass(frozen=True)
class ClassicalDistanceConfig(Config):
    """Settings of the focal-length distance (see the module docstring for the models)."""

    real_width_m: float = option(0.5, gt=0, le=20.0, doc="assumed real width of the target (m)")
    method: str = option("pinhole", choices=("pinhole", "published"),
                         doc="pinhole: angle subtended (exact off-axis); published: D = W·f/P")
    focal_px: float | None = option(None, gt=0, doc="published method's f (px); None = the camera's fx")
    box_abs_std_px: float = option(1.0, ge=0, doc="fixed σ of the box width (px)")
    box_rel_std: float = option(0.05, ge=0, le=1, doc="σ of the box width as a fraction of it (detector jitter)")
    width_rel_std: float = option(0.15, ge=0, le=2, doc="σ of the true width about real_width_m (yaw, type)")
    width_inflation: float = option(1.0, ge=1, doc="factor on the width term in σ_D (it is a bias shared by the "
                                                     "frames a tracker averages; see the module docstring)")
    border_px: float = option(1.0, ge=0, doc="a box this close to the image border counts as truncated (px)")
    truncated_rel_std: float = option(1.0, gt=0, doc="σ_D / D of a truncated box (uninformative)")
    min_width_px: float = option(1.0, gt=0, doc="narrower boxes are treated as this wide")

    PRESETS = {
        "default": {},
        "published": {"method": "published"},
    }


def range_sigma(distance_m: float, width_px: float, config: ClassicalDistanceConfig | None = None) -> float:
    """σ_D (m) = D·sqrt((σ_P/P)² + (k·w)²): σ_P = hypot(box_rel_std·P, box_abs_std_px), k·w = inflated width σ."""
    c = config or ClassicalDistanceConfig()
    d, p = _positive("distance_m", distance_m), _positive("width_px", width_px)
    rel_p = math.hypot(c.box_rel_std * p, c.box_abs_std_px) / p
    return d * math.hypot(rel_p, c.width_inflation * c.width_rel_std)


class ClassicalDistance:
    """The classical :class:`~perception.pipeline.DistanceEstimator`: range and σ from the box width.

    ``estimate(det, crop, intr)`` ignores ``crop``. ``calibrated(P_r, D_r, W_r)`` builds the
    published variant with f from one reference image.
    """

    def __init__(self, config: ClassicalDistanceConfig | str | None = None):
        if isinstance(config, str):
            config = ClassicalDistanceConfig.preset(config, field="distance")
        elif config is None:
            config = ClassicalDistanceConfig()
        elif not isinstance(config, ClassicalDistanceConfig):
            raise ValueError(f"config: {config!r} is not allowed; expected a ClassicalDistanceConfig or a preset "
                             f"name {sorted(ClassicalDistanceConfig.PRESETS)}")
        self.config = config

    @classmethod
    def calibrated(cls, reference_width_px: float, reference_distance_m: float, real_width_m: float,
                   **overrides: object) -> ClassicalDistance:
        """The published method with f = P_r·D_r/W_r and the same ``real_width_m`` for test boxes."""
        f = focal_from_reference(reference_width_px, reference_distance_m, real_width_m)
        try:
            cfg = ClassicalDistanceConfig(method="published", focal_px=f, real_width_m=real_width_m, **overrides)
        except TypeError as err:
            raise ConfigError("distance", f"{overrides!r} is not allowed: {err}") from None
        return cls(cfg)

    @property
    def bias_rel_std(self) -> float:
        """The part of σ_D / D that is a bias shared by all frames of one target (the width assumption)."""
        return self.config.width_inflation * self.config.width_rel_std

    def truncated(self, box: Box, intr: Intrinsics) -> bool:
        """Whether the box touches the image border (its width is then not the target's)."""
        b = self.config.border_px
        x0, y0, x1, y1 = box
        return x0 <= b or y0 <= b or x1 >= intr.width - b or y1 >= intr.height - b

    def estimate(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics) -> tuple[float, float]:
        """(range_m, sigma_m) of a detection from its box width."""
        del crop
        c = self.config
        x0, y0, x1, y1 = _check_box(det.box)
        width = max(x1 - x0, c.min_width_px)
        if c.method == "published":
            d = distance_from_width(width, c.real_width_m, c.focal_px if c.focal_px is not None else intr.fx)
        else:
            if x1 - x0 < c.min_width_px:
                xc = 0.5 * (x0 + x1)
                x0, x1 = xc - 0.5 * c.min_width_px, xc + 0.5 * c.min_width_px
            d = distance_from_box((x0, y0, x1, y1), c.real_width_m, intr)
        if self.truncated(det.box, intr):
            return d, d * max(c.truncated_rel_std, range_sigma(d, width, c) / d)
        return d, range_sigma(d, width, c)
