"""What a drone carries: nothing, a box attached under the body, or a box on a tether."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Payload:
    """A payload box. ``kind`` is "none", "attached" or "hanging"; sizes in m, mass in kg."""

    kind: str = "none"
    color: tuple[float, float, float] = (1.0, 0.45, 0.05)
    size: tuple[float, float, float] = (0.078, 0.09, 0.15)
    mass: float = 0.3
    tether_length: float = 0.6

    def __post_init__(self) -> None:
        if self.kind not in ("none", "attached", "hanging"):
            raise ValueError(f"payload.kind: {self.kind!r} is not allowed; choose one of "
                             "['none', 'attached', 'hanging']")

    @property
    def loaded(self) -> bool:
        return self.kind != "none"

    @property
    def carried_mass(self) -> float:
        """Mass the drone lifts because of the payload (kg)."""
        return self.mass if self.loaded else 0.0


NO_PAYLOAD = Payload()
