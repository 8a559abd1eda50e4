"""Error models of the learned perception models: what ``perception="surrogate"`` draws instead of
running the networks (DESIGN.md: "truth + error models measured from the learned models; no
rendering, for fast RL").

An :class:`ErrorModel` is fitted (:func:`fit_error_model`, :mod:`.fit`) from the learned models'
outputs on labelled crops (any labelled data: nothing here needs the simulator) and holds, per bin
of box width in pixels (where the information limit bites):

* the quantiles of the range error ``ln(range_pred / range_true)`` and the median reported
  sigma of log-range (``sigma_pred / range_pred``);
* the quantiles of the classifier's P(loaded) for loaded and for unloaded targets;
* the quantiles of the aim head's offset from where the target's centre truly images (u and v, in
  box widths): the pipeline measures the angles there;
* a :class:`Correlation` over frames for the range, the payload and the aim errors: the learned
  models' errors are far from independent from frame to frame (the same drone seen from nearly the
  same place), which is what makes a belief fused over frames less sure than independent draws
  would make it.

A draw at box width ``w`` reads each quantile function at ``u = Phi(z)``, where ``z`` is a stream of
normal scores (:class:`ErrorProcess`): a ``persistent`` share of its variance is an AR(1) process
with correlation ``rho`` per frame interval (the look of the drone, which changes slowly), the rest
is white (the detector's box jitter, new every frame), so the correlation at ``lag`` frames is
``persistent * rho**lag``. Between bin centres (the median width of each bin's samples) quantile
values are interpolated linearly in ``ln w`` (outside them the end bin holds). The two numbers are
fitted to the measured correlations of the normal scores at lags 1 .. ``max_lag`` frames within
sequences, so they describe errors over about a second and are extrapolated beyond.

Airframes differ at one box width (an FPV is ranged worse than a Quadrotor as wide), so a model
fitted with the samples' drone types also holds each type's own bins (``by_type``;
:meth:`ErrorModel.for_type`); the correlations are pooled over types. Files (:mod:`.files`) are
JSON: loading one never executes code.
"""

from perception.surrogate.fit import WIDTH_EDGES_PX, fit_correlation, fit_error_model, lag_correlations
from perception.surrogate.model import QUANTILES, Correlation, ErrorModel, ErrorProcess, WidthBin

__all__ = ["QUANTILES", "WIDTH_EDGES_PX", "Correlation", "ErrorModel", "ErrorProcess", "WidthBin",
           "fit_correlation", "fit_error_model", "lag_correlations"]
