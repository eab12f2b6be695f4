"""Online calibration of the turn model from the turns a closed loop observes.

Every wrinkle the camera sees is one measurement of the turn model (:class:`TurnModel`): the
unsigned planar angle of wrinkle ``k`` is

    y_k = b - d s_k + e_k + m_k,      e_k ~ N(0, sigma^2),  m_k ~ N(0, sigma_m^2)

with ``b`` the angle of a first turn (nominal x factor), ``d`` the loss per preceding same-side
wrinkle (``s_k`` of them, the paper's "systematic reduction in the bend angle as the number of
wrinkles increased"), ``sigma`` the turn-to-turn spread and ``m_k`` the error of measuring the
turn as the difference of two tracked headings (variance ``2 sigma_h^2`` for a heading std
``sigma_h``).

The estimate is the conjugate Bayesian linear regression with a normal-inverse-gamma prior
(e.g. Murphy, *Machine Learning: A Probabilistic Perspective*, 2012, section 7.6.3; Bishop,
*Pattern Recognition and Machine Learning*, 2006, section 3.3): with ``x_k = (1, -s_k)`` and
``beta = (b, d)``,

    beta | v ~ N(mu_0, v L_0^-1),   v ~ InvGamma(a_0, c_0)
    L_n = L_0 + X^T X,   mu_n = L_n^-1 (L_0 mu_0 + X^T y)
    a_n = a_0 + n / 2,   c_n = c_0 + (y^T y + mu_0^T L_0 mu_0 - mu_n^T L_n mu_n) / 2

where ``v = sigma^2 + sigma_m^2`` is the total variance of one observed turn (the measurement
noise is folded in: exact conjugacy needs one variance). The posterior mean of ``v`` is
``c_n / (a_n - 1)``, the covariance of ``beta`` is ``E[v] L_n^-1``, and the predictive variance
of the next turn (at streak ``s``) is ``E[v] (1 + x^T L_n^-1 x)``.

The prior is the design's turn model (its calibration where one is given): ``mu_0 = (b_0, d_0)``,
a prior standard deviation of ``b`` of the calibration's standard error, or without one
``prior_base_std_deg`` (default 1 deg: the reference's geometric 22.1 deg against the paper's
measured 21.5 +/- 1.5 deg), and of ``d`` the calibration's, or ``prior_decrement_std_deg``
(default 0.3 deg, the size of the assumed loss itself); ``a_0 = 2`` (the weakest prior with a
finite mean) and ``c_0 = sigma_0^2 + sigma_m^2``. The prior is written at the prior mean of
``v``, so the coefficient standard deviations are exact there.

What the planner gets (:meth:`OnlineTurnModel.turn_model`): the posterior mean angles (factor
``b / nominal``, decrement ``max(0, d)``) and the spread of the *turn itself*,
``sqrt(max(predictive variance - sigma_m^2, (0.1 deg)^2))``: the planner adds the measurement
error separately. Pure numpy, angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from vinedesign.model.turns import TurnModel

#: The smallest spread the online model hands the planner (deg): a few identical turns must not
#: make the planner certain.
MIN_SPREAD_DEG = 0.1


@dataclass
class TurnObservation:
    """One observed wrinkle: its side, its same-side streak before it, the measured unsigned angle (deg)."""

    side: str
    streak: int
    angle_deg: float

    def as_dict(self) -> dict:
        return {"side": self.side, "streak": self.streak, "angle_deg": round(float(self.angle_deg), 4)}


@dataclass
class OnlineTurnModel:
    """Normal-inverse-gamma estimate of (first-turn angle, streak decrement, spread), updated per turn.

    ``prior`` is the design's turn model; ``measurement_std_deg`` the tracker's heading std (each
    observed turn is the difference of two headings, so its measurement variance is twice its
    square).
    """

    prior: TurnModel
    measurement_std_deg: float = 0.0
    prior_base_std_deg: float = 1.0
    prior_decrement_std_deg: float = 0.3
    observations: list[TurnObservation] = field(default_factory=list)

    def __post_init__(self):
        s0 = max(float(self.prior.spread_deg), MIN_SPREAD_DEG)
        v_meas = self.turn_measurement_var
        self._v0 = s0 * s0 + v_meas
        # L_0 so that sqrt(v0 / L_0[i, i]) is the prior std of each coefficient
        base_std = self.prior_base_std_deg
        if self.prior.factor_std:
            base_std = max(float(self.prior.factor_std) * float(self.prior.nominal_deg), 0.05)
        dec_std = self.prior_decrement_std_deg
        if self.prior.streak_decrement_std_deg:
            dec_std = max(float(self.prior.streak_decrement_std_deg), 0.02)
        self._L0 = np.diag([self._v0 / base_std ** 2, self._v0 / dec_std ** 2])
        self._mu0 = np.array([float(self.prior.base_deg), float(self.prior.streak_decrement_deg)])
        self._a0 = 2.0
        self._c0 = self._v0 * (self._a0 - 1.0)

    @property
    def turn_measurement_var(self) -> float:
        """Variance (deg^2) of measuring one turn as the difference of two tracked headings."""
        return 2.0 * float(self.measurement_std_deg) ** 2

    def update(self, side: str, streak: int, angle_deg: float) -> None:
        """Add one observed turn (unsigned angle, deg) made after ``streak`` same-side wrinkles."""
        if not math.isfinite(float(angle_deg)):
            raise ValueError(f"observed turn angle {angle_deg!r} is not finite")
        self.observations.append(TurnObservation(str(side), int(streak), float(angle_deg)))

    def _posterior(self):
        X = np.array([[1.0, -float(o.streak)] for o in self.observations]).reshape(-1, 2)
        y = np.array([o.angle_deg for o in self.observations], dtype=float)
        Ln = self._L0 + X.T @ X
        mun = np.linalg.solve(Ln, self._L0 @ self._mu0 + X.T @ y)
        an = self._a0 + 0.5 * y.size
        cn = self._c0 + 0.5 * (float(y @ y) + float(self._mu0 @ self._L0 @ self._mu0) - float(mun @ Ln @ mun))
        return mun, Ln, an, max(cn, 1e-12)

    @property
    def estimate(self) -> dict:
        """Posterior means and standard deviations (deg) of the first-turn angle, the decrement and
        the spread, the predictive std of the next first turn, and the number of turns seen."""
        mun, Ln, an, cn = self._posterior()
        ev = cn / (an - 1.0)                      # E[v], v the total variance of one observed turn
        cov = ev * np.linalg.inv(Ln)
        # std of v from the inverse gamma (finite for a_n > 2), carried to sigma by the delta method
        v_std = ev / math.sqrt(an - 2.0) if an > 2.0 else math.inf
        turn_var = max(ev - self.turn_measurement_var, MIN_SPREAD_DEG ** 2)
        spread = math.sqrt(turn_var)
        predictive = math.sqrt(max(ev * (1.0 + float(np.linalg.inv(Ln)[0, 0])) - self.turn_measurement_var,
                                   MIN_SPREAD_DEG ** 2))
        return {"turns": len(self.observations),
                "base_deg": float(mun[0]), "base_std_deg": float(math.sqrt(cov[0, 0])),
                "streak_decrement_deg": float(mun[1]), "streak_decrement_std_deg": float(math.sqrt(cov[1, 1])),
                "spread_deg": spread, "spread_std_deg": (v_std / (2.0 * spread)) if math.isfinite(v_std) else None,
                "predictive_spread_deg": predictive}

    def turn_model(self) -> TurnModel:
        """The turn model the next replan uses: posterior mean angles and the predictive spread of a turn."""
        e = self.estimate
        nominal = float(self.prior.nominal_deg)
        return replace(self.prior, factor=e["base_deg"] / nominal,
                       streak_decrement_deg=max(0.0, e["streak_decrement_deg"]),
                       spread_deg=e["predictive_spread_deg"], calibrated=self.prior.calibrated or bool(self.observations),
                       factor_std=e["base_std_deg"] / nominal, streak_decrement_std_deg=e["streak_decrement_std_deg"],
                       spread_std_deg=e["spread_std_deg"])
