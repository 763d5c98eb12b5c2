"""The mixed H2/H∞ criterion, its hard bounds and the gain bounds of a synthesis."""

from __future__ import annotations

import math
from dataclasses import dataclass

from identification.errors import ConfigError

__all__ = ["Objective", "OBJECTIVE_KEYS", "DEFAULT_SUBOPTIMALITY"]

#: Fraction of the optimal H∞ bound given up (γ ≤ (1 + δ) γ*) to minimize the gain of
#: H∞-only designs.
DEFAULT_SUBOPTIMALITY = 0.01

OBJECTIVE_KEYS = ("hinf_weight", "h2_weight", "form", "hinf_bound", "h2_bound", "gain_bound",
                  "minimize_gain", "suboptimality")


def _num(spec, key, source, *, lo=None, positive=False):
    v = spec.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{source}.{key}: expected a number or null, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ConfigError(f"{source}.{key}: expected a finite number, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{source}.{key}: expected a positive number, got {v:g}")
    if lo is not None and v < lo:
        raise ConfigError(f"{source}.{key}: expected a number >= {lo:g}, got {v:g}")
    return v


@dataclass(frozen=True)
class Objective:
    """Weights, hard bounds and gain requirements of the synthesis.

    Attributes
    ----------
    hinf_weight, h2_weight : float >= 0
        ``a`` and ``b`` of ``a‖T∞‖² + b‖T2‖²`` (``form="squared"``, as ``msfsyn``) or
        ``a‖T∞‖ + b‖T2‖²`` (``form="linear"``). Both zero: pure pole placement.
    form : {"squared", "linear"}
    hinf_bound, h2_bound : float or None
        Hard constraints ``‖T∞‖ < γ0``, ``‖T2‖ < ν0``.
    gain_bound : float or None
        Hard bound ``‖K‖₂ <= gain_bound`` (spectral norm in the polytope's basis), imposed by
        the convex-concave linearization of ``K ᵀK ⪯ μ I`` (a sufficient condition).
    minimize_gain : bool or None
        Second stage that minimizes ``‖K‖`` subject to ``γ <= (1 + suboptimality) γ*`` (and
        the first stage's H2 level, if any). ``None`` (default): only for H∞-only designs,
        whose optimum is often reached only as ``‖K‖ → ∞``.
    suboptimality : float >= 0
        δ of that stage.
    """

    hinf_weight: float = 1.0
    h2_weight: float = 1.0
    form: str = "squared"
    hinf_bound: float | None = None
    h2_bound: float | None = None
    gain_bound: float | None = None
    minimize_gain: bool | None = None
    suboptimality: float = DEFAULT_SUBOPTIMALITY

    def __post_init__(self):
        if self.form not in ("squared", "linear"):
            raise ConfigError(f"objective.form: expected 'squared' or 'linear', got {self.form!r}")
        if self.hinf_weight < 0 or self.h2_weight < 0:
            raise ConfigError(f"objective: weights must be >= 0, got hinf_weight {self.hinf_weight:g}, "
                              f"h2_weight {self.h2_weight:g}")
        if not (self.suboptimality >= 0 and math.isfinite(self.suboptimality)):
            raise ConfigError(f"objective.suboptimality: expected a number >= 0, got {self.suboptimality!r}")

    @classmethod
    def from_spec(cls, spec: dict | None, *, has_h2: bool, source: str = "objective") -> Objective:
        spec = dict(spec or {})
        unknown = sorted(set(spec) - set(OBJECTIVE_KEYS))
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {unknown}; expected some of {list(OBJECTIVE_KEYS)}")
        hw = _num(spec, "hinf_weight", source, lo=0.0)
        bw = _num(spec, "h2_weight", source, lo=0.0)
        mg = spec.get("minimize_gain")
        if mg is not None and not isinstance(mg, bool):
            raise ConfigError(f"{source}.minimize_gain: expected true, false or null, got {mg!r}")
        sub = _num(spec, "suboptimality", source, lo=0.0)
        return cls(
            hinf_weight=1.0 if hw is None else hw,
            h2_weight=(1.0 if has_h2 else 0.0) if bw is None else bw,
            form=spec.get("form") or "squared",
            hinf_bound=_num(spec, "hinf_bound", source, positive=True),
            h2_bound=_num(spec, "h2_bound", source, positive=True),
            gain_bound=_num(spec, "gain_bound", source, positive=True),
            minimize_gain=mg,
            suboptimality=DEFAULT_SUBOPTIMALITY if sub is None else sub,
        )

    # -- what the problem contains ---------------------------------------------------------
    @property
    def uses_hinf(self) -> bool:
        return self.hinf_weight > 0 or self.hinf_bound is not None

    @property
    def uses_h2(self) -> bool:
        return self.h2_weight > 0 or self.h2_bound is not None

    @property
    def performance(self) -> bool:
        return self.uses_hinf or self.uses_h2

    @property
    def gain_stage(self) -> bool:
        """Whether the gain-minimization stage runs."""
        if self.minimize_gain is not None:
            return bool(self.minimize_gain) and self.uses_hinf
        return self.hinf_weight > 0 and self.h2_weight == 0

    def feasibility(self) -> Objective:
        """The hard constraints only (weights zero): what a feasibility test must keep."""
        return Objective(hinf_weight=0.0, h2_weight=0.0, form=self.form, hinf_bound=self.hinf_bound,
                         h2_bound=self.h2_bound, gain_bound=self.gain_bound, minimize_gain=False)

    def to_spec(self) -> dict:
        return {
            "hinf_weight": self.hinf_weight,
            "h2_weight": self.h2_weight,
            "form": self.form,
            "hinf_bound": self.hinf_bound,
            "h2_bound": self.h2_bound,
            "gain_bound": self.gain_bound,
            "minimize_gain": self.minimize_gain,
            "suboptimality": self.suboptimality,
        }
