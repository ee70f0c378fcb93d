"""A fiber closure of one or more Chiang lobes mixed by weight (no bpy).

One Chiang lobe (``chiang.far_field``) cannot hold what a filament's table scatters
back toward the light: silk's trilobal profile returns a warm sheen around the
specular cone at phi = 0 four times the fitted lobe's (the table's psi average, 0.23
against 0.055 1/sr at theta_i = 11 deg). A mix S = sum_k w_k S_k of Chiang lobes,
each with its own roughnesses, tilt, IOR and absorption, weights summing to 1, is
what Cycles renders as a Mix Shader of Principled Hair BSDF (Chiang) nodes: each lobe
conserves energy, so the mix does, and the mix of two lobes fitted to silk's table
doubles that sheen (0.117 1/sr) at the same energy. Lobes share the fiber's dye: lobe
k's absorption is lobe 0's times one factor, so the energy match (``fit``) scales
every lobe's absorption by the same per-channel multiplier.

What no Chiang lobe holds, the narrow coloured sheen itself, a ``reflection`` lobe
(``hair_reflection``, Cycles' Hair BSDF Reflection) takes: S = (1 - b) sum_k w_k S_k
+ b S_refl with b its weight, its colour the light's after crossing the dyed fiber.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..base.errors import InputError
from ..base.validation import check_real
from .chiang import ChiangParams, far_field
from .hair_reflection import ReflectionLobe
from .hair_reflection import far_field as reflection_far_field

MAX_LOBES = 2  # lobes a fitted fiber closure may have


@dataclass(frozen=True)
class LobeMix:
    """Chiang ``lobes`` mixed by ``weights`` (each in [0, 1], summing to 1), and an
    optional ``reflection`` lobe taking its weight of the whole."""

    lobes: tuple[ChiangParams, ...]
    weights: tuple[float, ...]
    reflection: "ReflectionLobe | None" = None

    def __post_init__(self) -> None:
        if not 1 <= len(self.lobes) <= MAX_LOBES or len(self.weights) != len(self.lobes):
            raise InputError(
                f"a lobe mix has 1 to {MAX_LOBES} lobes with one weight each, got "
                f"{len(self.lobes)} lobes and {len(self.weights)} weights"
            )
        for k, (lobe, weight) in enumerate(zip(self.lobes, self.weights, strict=True)):
            if not isinstance(lobe, ChiangParams):
                raise InputError(f"lobes[{k}] must be ChiangParams, got {type(lobe).__name__}")
            check_real(f"weights[{k}]", weight, 0.0, 1.0)
        if abs(sum(self.weights) - 1.0) > 1e-9:
            raise InputError(f"lobe weights must sum to 1, got {sum(self.weights)!r}")
        if self.reflection is not None and not isinstance(self.reflection, ReflectionLobe):
            raise InputError(
                f"reflection must be a ReflectionLobe, got {type(self.reflection).__name__}"
            )

    @classmethod
    def single(cls, params: ChiangParams) -> "LobeMix":
        return cls((params,), (1.0,))

    def far_field(self, theta_i, theta_o, phi_o, n_h: int = 24, phi_bin: float = 0.0):
        """S (1/sr, RGB) of the mix: the weighted sum of its lobes' ``chiang.far_field``
        (and of the reflection lobe's, where there is one)."""
        chiang = sum(
            w * far_field(lobe, theta_i, theta_o, phi_o, n_h=n_h, phi_bin=phi_bin)
            for lobe, w in zip(self.lobes, self.weights, strict=True)
        )
        if self.reflection is None:
            return chiang
        b = self.reflection.weight
        sheen = reflection_far_field(self.reflection, theta_i, theta_o, phi_o, phi_bin=phi_bin)
        return (1.0 - b) * chiang + b * sheen

    def as_dict(self) -> dict:
        record = {"lobes": [lobe.as_dict() for lobe in self.lobes], "weights": list(self.weights)}
        if self.reflection is not None:
            record["reflection"] = self.reflection.as_dict()
        return record

    @classmethod
    def from_dict(cls, record: dict) -> "LobeMix":
        """The mix an ``as_dict`` record holds (range-checked; KeyError or TypeError
        for a malformed record)."""
        lobes = tuple(ChiangParams.from_dict(lobe) for lobe in record["lobes"])
        reflection = record.get("reflection")
        return cls(
            lobes,
            tuple(float(w) for w in record["weights"]),
            None if reflection is None else ReflectionLobe.from_dict(reflection),
        )


def closure_far_field(closure: "ChiangParams | LobeMix", theta_i, theta_o, phi_o, **options):
    """S of one Chiang lobe or of a ``LobeMix`` (``options``: n_h, phi_bin)."""
    if isinstance(closure, LobeMix):
        return closure.far_field(theta_i, theta_o, phi_o, **options)
    return far_field(closure, theta_i, theta_o, phi_o, **options)
