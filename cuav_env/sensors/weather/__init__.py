"""Weather and sensor effects applied to rendered images, consistent between full frames and ROIs.

The camera renders either the full frame (``full_w x full_h`` pixels, e.g. 1920 x 1080) or an
ROI: the sub-rectangle ``[y0:y1, x0:x1]`` of that frame rendered on its own. Every effect
takes the image's place in the full frame (``x0, y0``, optionally ``x1, y1``) and is a
deterministic function of the seed, the frame index, the *full-resolution* pixel
coordinates and (for fog and particle occlusion) the range image, so that

    apply_weather(roi, depth[y0:y1, x0:x1], x0, y0, W, H, f, cfg, seed)
        == apply_weather(full, depth, 0, 0, W, H, f, cfg, seed)[y0:y1, x0:x1]

for the *exact* effects below. An image rendered at another resolution than the ROI it
covers (a 640 x 360 display frame of a 1920 x 1080 camera: ``x1=1920, y1=1080``) is
evaluated at the centres of its coarser pixels: positions and sizes are defined in
normalised full-frame units, so the effects look the same at any resolution.

Exact for ROIs (bit for bit, tested): colour shift, fog, rain / snow particles, lens drops,
sensor noise. Approximately equal: motion blur and JPEG need pixels outside the ROI. Render
the ROI with :func:`roi_margin` extra pixels on every side (``ceil(max|blur|/2) + 1`` for
the blur, plus 16 for JPEG), apply with the *expanded* ROI's ``x0, y0``, then crop the
margin away. JPEG blocks are then aligned with the full frame's 16-pixel grid (the image is
padded on the top/left to the grid); in our tests the cropped result then equals the full
frame's crop exactly for both effects, but only "within a level or two" is promised
(OpenCV switches to an FFT convolution for kernels of 11 px and more; libjpeg builds differ).

Per-pixel arithmetic is elementwise numpy on float32 (no OpenCV for those steps: its SIMD
and scalar code paths can round differently at row ends, which breaks ROI == crop).

Order inside :func:`apply_weather`: colour -> fog -> motion blur -> rain / snow -> lens drops
-> sensor noise -> JPEG (blur, noise and JPEG only with a :class:`SensorConfig`).
"""

from cuav_env.sensors.weather.apply import apply_weather
from cuav_env.sensors.weather.config import (
    ColorConfig,
    FogConfig,
    LensDropsConfig,
    ParticleConfig,
    RainConfig,
    SensorConfig,
    SnowConfig,
    WeatherConfig,
)
from cuav_env.sensors.weather.fog_color import apply_color, apply_fog, range_image
from cuav_env.sensors.weather.lens import apply_lens_drops
from cuav_env.sensors.weather.particles import apply_particles
from cuav_env.sensors.weather.sensor import (
    apply_jpeg,
    apply_motion_blur,
    apply_noise,
    apply_sensor,
    motion_blur_kernel,
    roi_margin,
)

__all__ = [
    "ColorConfig",
    "FogConfig",
    "LensDropsConfig",
    "ParticleConfig",
    "RainConfig",
    "SensorConfig",
    "SnowConfig",
    "WeatherConfig",
    "apply_color",
    "apply_fog",
    "apply_jpeg",
    "apply_lens_drops",
    "apply_motion_blur",
    "apply_noise",
    "apply_particles",
    "apply_sensor",
    "apply_weather",
    "motion_blur_kernel",
    "range_image",
    "roi_margin",
]
