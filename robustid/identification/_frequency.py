"""The frequency response of a :class:`~robustid.identification.results.Model`:
:class:`FrequencyResponse` and the methods ``frequency_response`` (``G_j(e^{iω dt})`` with
a delta-method band) and ``plot_bode``, which :class:`~robustid.Model` inherits from
:class:`FrequencyMethods`; and :func:`new_figure`, the figure of robustid's plots."""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_signal
from .._statistics import check_alpha
from ..model._identifiability import RESPONSE_SHARE, unidentified_share

__all__ = ["FrequencyResponse", "FrequencyMethods", "BAND_MARGIN_DB", "new_figure"]

#: The magnitude axis of :meth:`Model.plot_bode` shows at most this much (dB) of the band
#: beyond the curves: a band that wide (near a zero of ``G``) says only that the magnitude
#: there is unknown, and would squeeze the curves into a sliver of the axis.
BAND_MARGIN_DB = 40.0


class FrequencyResponse:
    """Frequency response of each input channel with its confidence band.

    Attributes
    ----------
    omega : ndarray (W,)
        Frequencies in rad/s (rad/sample when the sample time is unknown), up to the
        Nyquist frequency ``π / dt``.
    response : ndarray (m, W), complex
        ``G_j(e^{iω dt})``.
    magnitude, phase : ndarray (m, W)
        ``|G_j|`` and its unwrapped phase in radians.
    magnitude_bounds, phase_bounds : ndarray (2, m, W) or None
        Lower and upper ``(1 - alpha)`` bounds (delta method; of ``log |G|`` for the
        magnitude, so the band stays above 0), None without a covariance.
    alpha : float

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import Model, esr
    >>> m = Model(esr.Structure(1), [-0.5, 1.0], cov=np.diag([1e-4, 1e-4]))
    >>> fr = m.frequency_response(omega=[0.0, np.pi])
    >>> fr.magnitude.round(3).tolist(), fr.magnitude_bounds.shape
    ([[2.0, 0.667]], (2, 1, 2))
    """

    def __init__(self, omega, response, mag_bounds, phase_bounds, alpha):
        self.omega = omega
        self.response = response
        self.magnitude = np.abs(response)
        self.phase = np.unwrap(np.angle(response), axis=-1)
        self.magnitude_bounds = mag_bounds
        self.phase_bounds = phase_bounds
        self.alpha = alpha


def new_figure(fig, size: tuple[float, float]):
    """``fig``, or a new pyplot-managed figure of ``size`` inches (constrained layout)."""
    if fig is not None:
        return fig
    import matplotlib.pyplot as plt

    return plt.figure(figsize=size, layout="constrained")


class FrequencyMethods:
    """``frequency_response`` and ``plot_bode`` of :class:`~robustid.Model`, from its
    ``structure``, ``params`` (``_split``, ``b0``), ``cov``, ``unidentified``, ``dt``,
    ``time_unit``, ``u_names`` and ``y_name``."""

    def frequency_response(self, omega=None, *, alpha: float = 0.05) -> FrequencyResponse:
        r"""``G_j(e^{iω dt})`` with a ``(1 - alpha)`` band by the delta method.

        .. math::

            G_j(z) = \frac{B_j(z)}{A(z) z^{nk_j - 1}}, \qquad
            \frac{\partial \log G}{\partial \theta} = \frac{\partial G / \partial \theta}{G}
            = \frac{\partial \log |G|}{\partial \theta}
            + i \, \frac{\partial \arg G}{\partial \theta}

        The band of the magnitude is the delta-method band of ``log |G|``,
        ``|G| exp(± z_{1-α/2} sd)`` with ``sd² = g^T Σ g``, ``g = ∂ log|G| / ∂θ``: it is
        symmetric in dB and never reaches ``|G| = 0`` (a band of ``|G|`` itself would cross
        zero wherever the standard error exceeds the magnitude); the band of the phase
        is that of ``arg G``.

        Parameters
        ----------
        omega : array_like, optional
            Frequencies in rad/s (rad/sample when :attr:`time_unit` is ``"sample"``);
            default 200 log-spaced over the three decades below the Nyquist frequency
            ``π / dt``.
        alpha : float
            Band level (no band without a covariance).
        """
        n, m = self.order, self.dim_u
        alpha = check_alpha(alpha)
        nyq = math.pi / self.dt
        if omega is None:
            omega = np.logspace(math.log10(nyq) - 3.0, math.log10(nyq), 200)
        omega = as_signal(omega, "omega", allow_nan=False)
        if omega.size == 0 or np.any(omega < 0.0) or np.any(omega > nyq * (1.0 + 1e-12)):
            raise ValueError(
                f"omega must hold frequencies in [0, π / dt] = [0, {nyq:.6g}] "
                f"{self._frequency_unit}"
            )
        z = np.exp(1j * omega * self.dt)
        a, b, _ = self._split()
        b0 = self.b0
        feed = {j: n * (1 + m) + i for i, j in enumerate(self.structure.feedthrough)}
        powers = z[None, :] ** -np.arange(1, n + 1)[:, None]  # z^{-i}, i = 1…n
        A = 1.0 + a @ powers
        G = np.empty((m, omega.size), complex)
        jac = np.zeros((m, self.structure.n_theta, omega.size), complex)
        for j in range(m):
            lag = z ** -self.structure.lags[j]
            Bj = b0[j] + b[j] @ powers
            G[j] = Bj * lag / A
            jac[j, :n] = -G[j] * powers / A
            jac[j, n * (1 + j) : n * (2 + j)] = powers * lag / A
            if j in feed:
                jac[j, feed[j]] = lag / A
        if self.cov is None:
            return FrequencyResponse(omega, G, None, None, alpha)
        from scipy.stats import norm

        zq = norm.ppf(1.0 - alpha / 2.0)
        dlog = jac / np.where(G != 0, G, 1.0)[:, None, :]  # ∂ log G / ∂θ

        def half_width(g):
            w = zq * np.sqrt(np.einsum("jpw,pq,jqw->jw", g, self.cov, g).clip(0.0))
            # no band where the response depends on directions the data do not identify
            w[unidentified_share(np.moveaxis(g, 1, -1), self.unidentified) > RESPONSE_SHARE] = (
                np.nan
            )
            return w

        mag, phase = np.abs(G), np.unwrap(np.angle(G), axis=-1)
        w_mag, w_ph = half_width(np.real(dlog)), half_width(np.imag(dlog))
        mb = np.stack([mag * np.exp(-w_mag), mag * np.exp(w_mag)])
        pb = np.stack([phase - w_ph, phase + w_ph])
        return FrequencyResponse(omega, G, mb, pb, alpha)

    @property
    def _frequency_unit(self) -> str:
        return "rad/s" if self.time_unit == "s" else "rad/sample"

    def plot_bode(self, omega=None, *, alpha: float = 0.05, fig=None):
        """Bode plot (magnitude in dB, phase in degrees) with the confidence band.

        One curve per input (``input → output`` by their names), the band of
        :meth:`frequency_response` shaded (the magnitude axis shows at most
        :data:`BAND_MARGIN_DB` of it beyond the curves), the Nyquist frequency ``π / dt``
        dotted; frequencies in rad/s, or rad/sample when the sample time is unknown
        (:attr:`time_unit`).

        Parameters
        ----------
        omega, alpha
            As in :meth:`frequency_response`.
        fig : matplotlib.figure.Figure, optional
            Draw into it (two axes); default a new pyplot-managed figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn on.
        """
        fr = self.frequency_response(omega, alpha=alpha)
        fig = new_figure(fig, (8, 5))
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
        with np.errstate(divide="ignore"):  # |G| = 0 at a frequency: -inf dB, not drawn
            db = 20 * np.log10(fr.magnitude)
            db_band = None if fr.magnitude_bounds is None else 20 * np.log10(
                fr.magnitude_bounds)
        for j in range(self.dim_u):
            label = f"{self.u_names[j]} → {self.y_name}"
            (line,) = ax_m.semilogx(fr.omega, db[j], label=label)
            ax_p.semilogx(fr.omega, np.degrees(fr.phase[j]), color=line.get_color())
            if db_band is not None:
                ax_m.fill_between(fr.omega, *db_band[:, j], color=line.get_color(),
                                  alpha=0.25, lw=0)
                ax_p.fill_between(fr.omega, *np.degrees(fr.phase_bounds[:, j]),
                                  color=line.get_color(), alpha=0.25, lw=0)
        ok = None if db_band is None else np.isfinite(db) & np.isfinite(db_band).all(axis=0)
        if ok is not None and ok.any():
            low = max(db_band[0][ok].min(), db[ok].min() - BAND_MARGIN_DB)
            high = min(db_band[1][ok].max(), db[ok].max() + BAND_MARGIN_DB)
            pad = 0.05 * (high - low) if high > low else 1.0
            ax_m.set_ylim(low - pad, high + pad)
        nyq = math.pi / self.dt
        unit = self._frequency_unit
        for ax in (ax_m, ax_p):
            ax.axvline(nyq, color="0.4", ls=":", lw=1.2,
                       label=f"Nyquist π/dt = {nyq:.4g} {unit}" if ax is ax_m else None)
        ax_m.set_ylabel("magnitude (dB)")
        ax_p.set_ylabel("phase (deg)")
        ax_p.set_xlabel(f"frequency ({unit})")
        band = "" if fr.magnitude_bounds is None else f", {100 * (1 - alpha):g} % band"
        ax_m.set_title("frequency response" + band)
        ax_m.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return fig
