"""An ensemble of distance regressors of one architecture, trained with different seeds.

Members trained with different seeds make partly different errors, so their mean log-range
has a lower error than either alone (errors they share, such as the FPV's, stay), and their
spread belongs in the sigma:
the ensemble's log-variance is the members' mean variance plus the variance of their means
(the law of total variance for an equal mixture, in log-range). It has the interface of
:class:`~perception.distance.models.DistanceNet`, so everything that runs one runs the other.
"""

from __future__ import annotations

import torch
from torch import nn

from perception.distance.models import DistanceConfig, DistanceNet, DistanceOutputs, check_canonical_fx
from perception.distance.sigma_scale import SigmaScale


class DistanceEnsemble(nn.Module):
    """``members`` copies of :class:`DistanceNet` (``cfg``) whose outputs are combined;
    ``sigma_scale`` multiplies the combined sigma of log-range, ``canonical_fx`` is the members'
    training camera (see :class:`DistanceNet`)."""

    def __init__(self, cfg: DistanceConfig, members: int, sigma_scale: float | SigmaScale = 1.0,
                 canonical_fx: float | None = None):
        super().__init__()
        if isinstance(members, bool) or not isinstance(members, int) or members < 2:
            raise ValueError(f"members: {members!r} is not allowed; an ensemble has an integer >= 2 members")
        self.cfg = cfg
        self.sigma_scale = SigmaScale.parse(sigma_scale)
        self.canonical_fx = check_canonical_fx(canonical_fx)
        self.members = nn.ModuleList(DistanceNet(cfg) for _ in range(members))

    @property
    def has_aim(self) -> bool:
        """Whether the members predict the aim point."""
        return self.cfg.aim_weight > 0

    def forward(self, x: torch.Tensor, geom: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(log-distance mean, log-variance of log-distance), each (N,)."""
        out = self.forward_all(x, geom)
        return out.mu, out.log_var

    def forward_all(self, x: torch.Tensor, geom: torch.Tensor) -> DistanceOutputs:
        """The members' mean of every head; the log-variance from the law of total variance."""
        outs = [m.forward_all(x, geom) for m in self.members]
        mus = torch.stack([o.mu for o in outs])
        var = torch.stack([o.log_var.exp() for o in outs]).mean(0) + mus.var(0, unbiased=False)
        types = torch.stack([o.types for o in outs]).mean(0) if outs[0].types is not None else None  # type: ignore[misc]
        aim = torch.stack([o.aim for o in outs]).mean(0) if outs[0].aim is not None else None  # type: ignore[misc]
        log_var = var.log() + 2.0 * self.sigma_scale.log_scale(geom[:, 0])
        return DistanceOutputs(mus.mean(0), log_var.clamp(-12.0, 4.0), types, aim)

    to_metres = staticmethod(DistanceNet.to_metres)

    @classmethod
    def of(cls, nets: list[DistanceNet]) -> DistanceEnsemble:
        """An ensemble holding copies of ``nets`` (all of one architecture)."""
        cfgs = {n.cfg for n in nets}
        if len(cfgs) != 1:
            raise ValueError(f"members: {len(cfgs)} different architectures given; an ensemble's members share one "
                             f"({[c.to_dict() for c in cfgs]})")
        scaled = [n.sigma_scale for n in nets if not n.sigma_scale.is_identity]
        if scaled:
            raise ValueError(f"members: {len(scaled)} calibrated regressor(s) given (sigma_scale "
                             f"{scaled[0].describe()}); "
                             "combine uncalibrated regressors, then calibrate the ensemble")
        focal = {n.canonical_fx for n in nets}
        if len(focal) != 1:
            raise ValueError(f"members: canonical_fx {sorted(focal, key=str)} differ; an ensemble's members were "
                             "trained on one camera")
        ens = cls(nets[0].cfg, len(nets), canonical_fx=focal.pop())
        for dst, src in zip(ens.members, nets, strict=True):
            dst.load_state_dict(src.state_dict())
        return ens.eval()


RangeNet = DistanceNet | DistanceEnsemble
"""Either kind of trained range network: everything that takes one takes the other."""
