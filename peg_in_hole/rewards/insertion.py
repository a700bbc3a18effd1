"""The insertion-stage reward (paper §3.2.3, Eq. 11–15, Fig. 4) and its traditional alternative.

``r_in = w⁺·r⁺ + w⁻·r⁻`` with ``r⁻ = −k/k_max`` and ``r⁺`` the quality of the step:

- fuzzy (the paper's method): a two-layer system. Layer 1 has a position system over the depth
  d_z and the step's progress Δz, and a force system over the peak |F| and |M| of the step; each
  gives 1.0 at its best state and 0.1 at its worst. Layer 2 reads the two layer-1 outputs as
  levels on [0.1, 1.0], low to high, and gives 1.00 for two best and 0.11 for two worst.
- traditional (the ablation of §5.2): ``w1·(w3·d̂_z + w4·Δ̂z) + w2·(1 − Γ̂_m)``, every input
  normalized to [0, 1] over the same domains the fuzzy systems use; Γ̂_m is the larger of the
  normalized peak force and peak torque (Eq. 15).

Fig. 4 is kept verbatim. Its position table has rows Δz and columns d_z; its force table is read
with rows force and columns torque; layer 2 with rows the position output and columns the force
output. The first label (VG) sits at the best edge of each layer-1 input (deepest, most
progress, least force) and at the low edge (0.1) of each layer-2 input.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from peg_in_hole.rewards.fuzzy import FuzzyInputConfig, FuzzySystem, FuzzySystemConfig
from peg_in_hole.rewards.terms import (
    FloatOrArray,
    RewardTerms,
    as_inputs,
    check_finite,
    clip01,
    completion,
    weighted_total,
)

SUCCESS_DEPTH_MM = 10.0
"""Default insertion depth that counts as success, mm; the depth domain is [0, this]."""

PAPER_FIG4_POSITION: tuple[tuple[float, ...], ...] = (
    (1.0, 0.9, 0.8, 0.6, 0.5),
    (1.0, 0.9, 0.7, 0.5, 0.4),
    (0.9, 0.8, 0.7, 0.5, 0.3),
    (0.8, 0.6, 0.4, 0.2, 0.1),
    (0.7, 0.5, 0.4, 0.3, 0.1),
)
"""Fig. 4, d_z–Δz rule base as printed: rows Δz, columns d_z, labels VG … VB."""

PAPER_FIG4_FORCE: tuple[tuple[float, ...], ...] = (
    (1.0, 1.0, 0.9, 0.8, 0.7),
    (1.0, 0.9, 0.8, 0.7, 0.6),
    (0.8, 0.7, 0.6, 0.4, 0.4),
    (0.6, 0.5, 0.4, 0.3, 0.2),
    (0.4, 0.4, 0.3, 0.2, 0.1),
)
"""Fig. 4, force–moment rule base as printed: rows force, columns torque, labels VG … VB."""

PAPER_FIG4_LAYER2: tuple[tuple[float, ...], ...] = (
    (0.11, 0.16, 0.23, 0.33, 0.48),
    (0.11, 0.16, 0.33, 0.33, 0.48),
    (0.16, 0.23, 0.33, 0.48, 0.69),
    (0.16, 0.23, 0.48, 0.69, 1.00),
    (0.23, 0.33, 0.48, 0.69, 1.00),
)
"""Fig. 4, second-layer rule base as printed: rows position output, columns force output."""

INSERTION_QUALITIES = ("fuzzy", "traditional")
"""Valid values of :attr:`InsertionRewardConfig.quality`."""


def _position_default() -> FuzzySystemConfig:
    return FuzzySystemConfig(
        rows=FuzzyInputConfig(domain=(0.0, 0.8), first_set_at="high"),
        cols=FuzzyInputConfig(domain=(0.0, SUCCESS_DEPTH_MM), first_set_at="high"),
        table=PAPER_FIG4_POSITION,
    )


def _force_default() -> FuzzySystemConfig:
    return FuzzySystemConfig(
        rows=FuzzyInputConfig(domain=(0.0, 150.0), first_set_at="low"),
        cols=FuzzyInputConfig(domain=(0.0, 3.0), first_set_at="low"),
        table=PAPER_FIG4_FORCE,
    )


def _layer2_default() -> FuzzySystemConfig:
    return FuzzySystemConfig(
        rows=FuzzyInputConfig(domain=(0.1, 1.0), first_set_at="low"),
        cols=FuzzyInputConfig(domain=(0.1, 1.0), first_set_at="low"),
        table=PAPER_FIG4_LAYER2,
    )


@dataclass(frozen=True)
class TraditionalInsertionConfig:
    """Weights of the deterministic quality of §5.2; w1 + w2 = 1 and w3 + w4 = 1."""

    w1: float = 0.3
    """Weight of the position part (depth and progress)."""
    w2: float = 0.7
    """Weight of the force part, 1 − normalized peak force/torque."""
    w3: float = 0.5
    """Weight of the normalized depth inside the position part."""
    w4: float = 0.5
    """Weight of the normalized progress Δz inside the position part."""


@dataclass(frozen=True)
class InsertionRewardConfig:
    """Weights and parts of the insertion reward; defaults are the paper's values."""

    w_quality: float = 14.0
    """ω⁺_in, weight of the quality term r⁺ (Eq. 11)."""
    w_time: float = 8.0
    """ω⁻_in, weight of the speed term r⁻ = −k/k_max (Eq. 11–12)."""
    max_steps: int = 30
    """k^m_in, the step limit of an insertion episode (Eq. 12): the env fills in its
    ``task.max_steps``, and refuses another value here (set ``task.max_steps``)."""
    quality: str = "fuzzy"
    """Which r⁺ to use: "fuzzy" (the paper's method) or "traditional" (the §5.2 ablation)."""
    position: FuzzySystemConfig = field(default_factory=_position_default)
    """Layer-1 position system: rows progress Δz in mm, columns depth d_z in mm."""
    force: FuzzySystemConfig = field(default_factory=_force_default)
    """Layer-1 force system: rows peak |F| in N, columns peak |M| in N·m."""
    layer2: FuzzySystemConfig = field(default_factory=_layer2_default)
    """Layer-2 system: rows the position output, columns the force output."""
    traditional: TraditionalInsertionConfig = field(default_factory=TraditionalInsertionConfig)
    """The deterministic r⁺ used when ``quality == "traditional"``."""
    success_completion: bool = False
    """On success, also pay the steps left as if held at the best state (term ``completion``).

    Eq. 11 pays about +13 per step until late in an episode, so ending it by succeeding forfeits
    reward and hovering short of the success depth pays more. With this on, the success step
    adds Σ_{k'=k+1}^{k_max} (w⁺ − w⁻·k'/k_max), the most any continuation could earn, so
    succeeding early is never worse than waiting. Off by default: the paper's Eq. 11 exactly.
    """

    def with_success_depth(self, depth_mm: float) -> InsertionRewardConfig:
        """This configuration with the depth domain [0, depth_mm]."""
        cols = replace(self.position.cols, domain=(0.0, float(depth_mm)))
        return replace(self, position=replace(self.position, cols=cols))

    def with_t_norm(self, t_norm: str) -> InsertionRewardConfig:
        """This configuration with every fuzzy system firing by ``t_norm``."""
        return replace(
            self,
            position=replace(self.position, t_norm=t_norm),
            force=replace(self.force, t_norm=t_norm),
            layer2=replace(self.layer2, t_norm=t_norm),
        )

    @property
    def success_depth_mm(self) -> float:
        """Upper edge of the depth domain, mm."""
        return float(self.position.cols.domain[1])


class InsertionReward:
    """The insertion reward of Eq. 11 for one configuration; floats or arrays in, same out."""

    def __init__(self, config: InsertionRewardConfig | None = None) -> None:
        config = InsertionRewardConfig() if config is None else config
        check_finite("insertion.w_quality", config.w_quality)
        check_finite("insertion.w_time", config.w_time)
        if not isinstance(config.max_steps, int) or config.max_steps < 1:
            raise ValueError(
                f"insertion.max_steps must be an integer >= 1, got {config.max_steps!r}"
            )
        if config.quality not in INSERTION_QUALITIES:
            raise ValueError(
                f"insertion.quality must be one of {INSERTION_QUALITIES}, got {config.quality!r}"
            )
        _validate_traditional(config.traditional)
        self.config = config
        self._position = FuzzySystem(config.position, name="insertion.position")
        self._force = FuzzySystem(config.force, name="insertion.force")
        self._layer2 = FuzzySystem(config.layer2, name="insertion.layer2")
        self.weights = {"quality": config.w_quality, "time": config.w_time}

    def quality(
        self,
        depth_mm: FloatOrArray,
        dz_mm: FloatOrArray,
        max_force_n: FloatOrArray,
        max_torque_nm: FloatOrArray,
    ) -> FloatOrArray:
        """r⁺ in [0, 1] of a step that reached ``depth_mm`` after progressing ``dz_mm``."""
        d, dz, f, m = as_inputs(
            depth_mm=depth_mm, dz_mm=dz_mm, max_force_n=max_force_n, max_torque_nm=max_torque_nm
        )
        return self._quality(d, dz, abs(f), abs(m))

    def layers(
        self,
        depth_mm: FloatOrArray,
        dz_mm: FloatOrArray,
        max_force_n: FloatOrArray,
        max_torque_nm: FloatOrArray,
    ) -> dict[str, FloatOrArray]:
        """The fuzzy system's layer outputs: ``position``, ``force`` (layer 1) and ``quality``."""
        d, dz, f, m = as_inputs(
            depth_mm=depth_mm, dz_mm=dz_mm, max_force_n=max_force_n, max_torque_nm=max_torque_nm
        )
        position = self._position(dz, d)
        force = self._force(abs(f), abs(m))
        return {"position": position, "force": force, "quality": self._layer2(position, force)}

    def _quality(
        self, d: FloatOrArray, dz: FloatOrArray, f: FloatOrArray, m: FloatOrArray
    ) -> FloatOrArray:
        if self.config.quality == "fuzzy":
            return self._layer2(self._position(dz, d), self._force(f, m))
        t = self.config.traditional
        depth_hat = clip01(d / self.config.success_depth_mm)
        progress_hat = clip01(dz / self.config.position.rows.domain[1])
        f_hat = clip01(f / self.config.force.rows.domain[1])
        m_hat = clip01(m / self.config.force.cols.domain[1])
        peak_hat = max(f_hat, m_hat) if isinstance(f_hat, float) else np.maximum(f_hat, m_hat)
        return t.w1 * (t.w3 * depth_hat + t.w4 * progress_hat) + t.w2 * (1.0 - peak_hat)

    def __call__(
        self,
        depth_mm: FloatOrArray,
        dz_mm: FloatOrArray,
        max_force_n: FloatOrArray,
        max_torque_nm: FloatOrArray,
        step: FloatOrArray,
        success: FloatOrArray = False,
    ) -> RewardTerms:
        """Terms ``quality`` (r⁺) and ``time`` (r⁻) and their weighted total after ``step``.

        With ``success_completion`` there is a third term, ``completion`` (weight 1), non-zero
        on the success step only.
        """
        d, dz, f, m, k = as_inputs(
            depth_mm=depth_mm,
            dz_mm=dz_mm,
            max_force_n=max_force_n,
            max_torque_nm=max_torque_nm,
            step=step,
        )
        terms = {
            "quality": self._quality(d, dz, abs(f), abs(m)),
            "time": -k / self.config.max_steps,
        }
        if not self.config.success_completion:
            return weighted_total(terms, self.weights)
        terms["completion"] = self._completion(k, success)
        return weighted_total(terms, {**self.weights, "completion": 1.0})

    def _completion(self, k: FloatOrArray, success: FloatOrArray) -> FloatOrArray:
        c = self.config
        return completion(k, success, c.max_steps, c.w_quality, c.w_time)


def _validate_traditional(t: TraditionalInsertionConfig) -> None:
    for name in ("w1", "w2", "w3", "w4"):
        value = getattr(t, name)
        check_finite(f"insertion.traditional.{name}", value)
        if value < 0:
            raise ValueError(f"insertion.traditional.{name} must be >= 0, got {value!r}")
    for a, b in (("w1", "w2"), ("w3", "w4")):
        total = getattr(t, a) + getattr(t, b)
        if abs(total - 1.0) > 1e-9:
            raise ValueError(
                f"insertion.traditional.{a} + {b} must equal 1 (paper §5.2), got {total!r}"
            )


@lru_cache(maxsize=1)
def _default_insertion() -> InsertionReward:
    return InsertionReward()


def insertion_fuzzy_reward(
    depth_mm: FloatOrArray,
    dz_mm: FloatOrArray,
    max_force_n: FloatOrArray,
    max_torque_nm: FloatOrArray,
) -> FloatOrArray:
    """r⁺ in [0, 1] of the paper's insertion reward (two-layer fuzzy system of Fig. 4).

    Default domains: depth [0, 10 mm] (the success depth), progress Δz [0, 0.8 mm], peak force
    [0, 150 N], peak torque [0, 3 N·m]; min firing. Floats give a float; equal-shaped arrays
    give that shape.
    """
    return _default_insertion().quality(depth_mm, dz_mm, max_force_n, max_torque_nm)
