"""Procedural sky background: elevation gradient, horizon haze, sun glow and clouds.

Everything here is a function of the *world direction of the pixel's ray* (and the config),
never of the camera position or of which part of the frame is being rendered. The camera
renders either the full frame or an ROI ``[y0:y1, x0:x1]`` of it; :func:`sky_image` takes the
ROI in full-resolution pixels, so the sky of an ROI rendered at its native size is exactly
(bit for bit) the crop of the full-frame sky. A full frame rendered at a lower resolution
(``out_size`` smaller than the ROI) samples the same directions at the centres of its
coarser pixels, so it looks the same at any resolution.

Exactness: per-pixel arithmetic is elementwise numpy float32 using only ``+ - * /``,
``sqrt``, ``floor`` and table look-ups (no transcendental functions, whose SIMD and scalar
code paths could round differently), plus ``cv2.remap`` for the bilinear cloud look-up
(each output pixel computed from its own coordinates; tested), so a pixel's value does not
depend on the extent of the image it is part of.

Cost (2-core VM, median): 640 x 360 frame 4 ms clear / 7-9 ms with clouds; 40 x 30 ROI
0.1-0.25 ms; 1920 x 1080 32-64 ms.

Clouds are a periodic Gaussian random field (spectral synthesis, cached per seed) on a
horizontal layer at ``cloud_altitude_m``: a ray ``d`` meets it at ``h * (dx, dy) / dz``
(measured from the point under the camera, so the clouds move with the observer, like a
distant layer would; they depend on direction only). They fade toward the horizon into a
uniform band of their mean cover, which also hides the layer's aliasing there.

Typical use by the camera::

    sky = sky_image(cfg, R_wc, (fx, fy, cx, cy), roi=(x0, y0, x1, y1), out_size=(w, h))
    rgb = composite(rgb, seg, sky)          # pixels with seg == -1 get the sky
"""

from cuav_env.sensors.sky.config import SkyConfig, sun_direction
from cuav_env.sensors.sky.rays import ray_directions
from cuav_env.sensors.sky.render import composite, sky_image

__all__ = ["SkyConfig", "composite", "ray_directions", "sky_image", "sun_direction"]
