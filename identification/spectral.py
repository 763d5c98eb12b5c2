"""Data-based model checks: a non-parametric frequency response from the recording, and the
ARX model's frequency response with an uncertainty band from its parameter covariance.

Non-parametric estimate (:func:`welch_frf`)
-------------------------------------------
Welch averaging of Hann-windowed, mean-removed segments with 50 % overlap gives the auto and
cross spectra ``Puu``, ``Pyy``, ``Puy``; the H1 estimate is ``Ĥ = Puy / Puu`` and the magnitude
squared coherence ``γ² = |Puy|² / (Puu Pyy)``. The confidence region of ``Ĥ`` at level
``1 − α`` is the disk ``|H − Ĥ| ≤ r`` with (Bendat & Piersol, *Random Data*, 4th ed., sec.
9.2.4, confidence intervals of frequency response estimates)::

    r² = 2 / (n − 2) · F(2, n − 2; 1 − α) · (1 − γ²) / γ² · |Ĥ|²,    n = 2 n_d

where ``n_d`` is the number of independent averages; for Hann windows overlapped 50 % the
variance of a Welch average of K segments equals that of ``K / 1.056`` independent ones
(Welch 1967: ``1 + 2 c²`` with the overlap correlation ``c = 0.167``), used as ``n_d``. The band
is ``|Ĥ| ± r`` in magnitude and ``± arcsin(r / |Ĥ|)`` in phase; where ``r ≥ |Ĥ|`` the lower
magnitude is clipped :data:`BAND_FLOOR_DB` below the estimate and the phase is ±180°.
Segments are processed in batches, so the memory is independent of the record length.

Model band (:func:`arx_frequency_response`)
-------------------------------------------
``G(e^{jωdt}) = e^{−jω nk dt} B / A`` with first-order propagation of the covariance ``Σ`` of
``θ = [a, b]``: ``∂ ln G/∂a_i = −z^{−i}/A``, ``∂ ln G/∂b_j = z^{−(j−1)}/B``, so
``var ln|G| = Re(g)ᵀ Σ Re(g)`` and ``var ∠G = Im(g)ᵀ Σ Im(g)``; the band is ``± z σ`` with the
two-sided normal quantile ``z`` (1.96 at 95 %). Tested against Monte-Carlo draws from
``N(θ, Σ)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import IdentificationError

__all__ = ["SpectralEstimate", "ModelResponse", "welch_frf", "arx_frequency_response",
           "default_nperseg", "CONFIDENCE", "BAND_FLOOR_DB", "MAX_NPERSEG", "MIN_NPERSEG"]

#: Confidence level of the bands.
CONFIDENCE = 0.95
#: Lower magnitude band clipped this many dB below the estimate where the band reaches zero.
BAND_FLOOR_DB = 60.0
#: Segment length bounds (samples) of the default Welch estimate.
MAX_NPERSEG = 1024
MIN_NPERSEG = 32
#: Segments per FFT batch (memory: batch × nperseg complex values).
BATCH_SEGMENTS = 256
#: Variance inflation of 50 %-overlapped Hann segments (Welch 1967): 1 + 2·0.167².
HANN_OVERLAP_FACTOR = 1.0 + 2.0 * 0.167**2


@dataclass(frozen=True)
class SpectralEstimate:
    """Non-parametric frequency response estimate of one recording.

    Attributes
    ----------
    w : ndarray, shape (F,)
        Frequencies in rad/s, ``0 < w <= π/dt``.
    H : ndarray of complex, shape (F,)
        H1 estimate ``Puy / Puu`` (output units per input unit).
    coherence : ndarray, shape (F,)
        Magnitude squared coherence in [0, 1].
    mag_db, phase_deg : ndarray, shape (F,)
    mag_db_lo, mag_db_hi, phase_deg_lo, phase_deg_hi : ndarray, shape (F,)
        Confidence band at :data:`CONFIDENCE`.
    nperseg, n_segments : int
    method : str
    """

    w: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    mag_db_lo: np.ndarray
    mag_db_hi: np.ndarray
    phase_deg_lo: np.ndarray
    phase_deg_hi: np.ndarray
    nperseg: int
    n_segments: int
    method: str

    def to_dict(self) -> dict:
        return {
            "w": self.w, "mag_db": self.mag_db, "phase_deg": self.phase_deg,
            "coherence": self.coherence, "mag_db_lo": self.mag_db_lo, "mag_db_hi": self.mag_db_hi,
            "phase_deg_lo": self.phase_deg_lo, "phase_deg_hi": self.phase_deg_hi,
            "confidence": CONFIDENCE, "nperseg": self.nperseg, "n_segments": self.n_segments,
            "method": self.method,
        }


@dataclass(frozen=True)
class ModelResponse:
    """Frequency response of an ARX model with its covariance band (see module docstring)."""

    w: np.ndarray
    G: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    mag_db_lo: np.ndarray
    mag_db_hi: np.ndarray
    phase_deg_lo: np.ndarray
    phase_deg_hi: np.ndarray
    method: str

    def to_dict(self) -> dict:
        return {
            "w": self.w, "mag_db": self.mag_db, "phase_deg": self.phase_deg,
            "mag_db_lo": self.mag_db_lo, "mag_db_hi": self.mag_db_hi,
            "phase_deg_lo": self.phase_deg_lo, "phase_deg_hi": self.phase_deg_hi,
            "confidence": CONFIDENCE, "method": self.method,
        }


def _db(x):
    return 20.0 * np.log10(np.maximum(np.abs(x), 1e-300))


def default_nperseg(n: int) -> int:
    """Power of two near N/8 within [MIN_NPERSEG, MAX_NPERSEG] (about 16 averages or more)."""
    p = 2 ** int(np.floor(np.log2(max(n // 8, 1))))
    return int(min(max(p, MIN_NPERSEG), MAX_NPERSEG))


def welch_frf(u, y, *, dt: float, nperseg: int | None = None, confidence: float = CONFIDENCE,
              label: str = "data") -> SpectralEstimate:
    """H1 frequency-response estimate with coherence and confidence band (module docstring).

    Parameters
    ----------
    u, y : ndarray, shape (N,)
        Input and output samples (any operating point: each segment's mean is removed).
    dt : float
        Sample time, s.
    nperseg : int, optional
        Segment length (default :func:`default_nperseg`).
    confidence : float
        Level of the band, in (0, 1).

    Returns
    -------
    SpectralEstimate
        At the FFT bins ``w_k = 2π k / (nperseg dt)``, ``k = 1 … nperseg/2``.
    """
    from scipy.stats import f as f_dist

    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    N = u.size
    L = int(nperseg or default_nperseg(N))
    if L < 4 or L > N:
        raise IdentificationError(f"{label}: Welch segment length {L} must be in 4..{N} samples")
    step = L // 2
    K = 1 + (N - L) // step
    win = np.hanning(L + 2)[1:-1]  # strictly positive Hann window
    nf = L // 2 + 1
    Suu = np.zeros(nf)
    Syy = np.zeros(nf)
    Suy = np.zeros(nf, dtype=complex)
    starts = np.arange(K) * step
    for b0 in range(0, K, BATCH_SEGMENTS):
        idx = starts[b0 : b0 + BATCH_SEGMENTS, None] + np.arange(L)[None, :]
        U = u[idx]
        Y = y[idx]
        U -= U.mean(axis=1, keepdims=True)
        Y -= Y.mean(axis=1, keepdims=True)
        FU = np.fft.rfft(U * win, axis=1)
        FY = np.fft.rfft(Y * win, axis=1)
        Suu += np.sum(np.abs(FU) ** 2, axis=0)
        Syy += np.sum(np.abs(FY) ** 2, axis=0)
        Suy += np.sum(np.conj(FU) * FY, axis=0)
    k = np.arange(1, nf)
    w = 2.0 * np.pi * k / (L * dt)
    Suu, Syy, Suy = Suu[1:], Syy[1:], Suy[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.where(Suu > 0, Suy / np.where(Suu > 0, Suu, 1.0), 0.0)
        coh = np.where((Suu > 0) & (Syy > 0), np.abs(Suy) ** 2 / (Suu * np.where(Syy > 0, Syy, 1.0)), 0.0)
    coh = np.clip(coh, 0.0, 1.0)
    n_d = max(K / HANN_OVERLAP_FACTOR, 1.0)
    dof = 2.0 * n_d
    mag = np.abs(H)
    if dof > 2.0:
        F = f_dist.ppf(confidence, 2, dof - 2.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.sqrt(np.where(coh > 0, 2.0 / (dof - 2.0) * F * (1.0 - coh) / coh, np.inf))
    else:
        ratio = np.full(mag.shape, np.inf)
    r = ratio * mag
    lo = np.where(r < mag, mag - r, mag * 10 ** (-BAND_FLOOR_DB / 20))
    phase = np.degrees(np.unwrap(np.angle(H)))
    dphi = np.degrees(np.arcsin(np.clip(np.where(mag > 0, r / np.where(mag > 0, mag, 1.0), 1.0), 0, 1)))
    dphi = np.where(r >= mag, 180.0, dphi)
    method = (f"Welch H1 = Puy/Puu (Hann, nperseg = {L}, 50 % overlap, {K} segments); "
              f"{100 * confidence:.0f} % band from the coherence (Bendat & Piersol)")
    return SpectralEstimate(w, H, coh, _db(H), phase, _db(lo), _db(mag + r), phase - dphi,
                            phase + dphi, L, int(K), method)


def arx_frequency_response(model, w, *, confidence: float = CONFIDENCE) -> ModelResponse:
    """``G(e^{jω dt})`` of an :class:`~identification.arx.ArxModel` with its covariance band.

    Parameters
    ----------
    model : ArxModel
        With ``covariance`` (order ``[a, b, c?]``; the offset does not enter G).
    w : array_like, shape (F,)
        Frequencies in rad/s (up to π/dt).
    confidence : float
        Level of the band.

    Returns
    -------
    ModelResponse
    """
    from scipy.stats import norm

    w = np.asarray(w, dtype=float).ravel()
    dt = model.dt
    zinv = np.exp(-1j * w * dt)
    na, nb, nk = model.na, model.nb, model.nk
    Apow = zinv[:, None] ** np.arange(1, na + 1)[None, :]  # z^-i, i = 1..na
    Bpow = zinv[:, None] ** np.arange(nb)[None, :]  # z^-(j-1), j = 1..nb
    A = 1.0 + Apow @ model.a
    B = Bpow @ model.b
    G = zinv**nk * B / A
    zq = float(norm.ppf(0.5 + confidence / 2.0))
    s_mag = np.zeros(w.size)
    s_ph = np.zeros(w.size)
    if model.covariance is not None:
        cov = np.asarray(model.covariance)[: na + nb, : na + nb]
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.hstack([-Apow / A[:, None], Bpow / B[:, None]])
        gr, gi = g.real, g.imag
        s_mag = np.sqrt(np.maximum(np.einsum("fi,ij,fj->f", gr, cov, gr), 0.0))
        s_ph = np.sqrt(np.maximum(np.einsum("fi,ij,fj->f", gi, cov, gi), 0.0))
        s_mag = np.where(np.isfinite(s_mag), s_mag, np.inf)
        s_ph = np.where(np.isfinite(s_ph), s_ph, np.inf)
    mag_db = _db(G)
    phase = np.degrees(np.unwrap(np.angle(G)))
    dmag = zq * s_mag * 20.0 / np.log(10.0)
    dph = np.minimum(np.degrees(zq * s_ph), 180.0)
    dmag = np.minimum(dmag, BAND_FLOOR_DB)
    method = (f"ARX frequency response at dt = {dt:g} s (delay included); {100 * confidence:.0f} % "
              "band by first-order propagation of the parameter covariance")
    return ModelResponse(w, G, mag_db, phase, mag_db - dmag, mag_db + dmag, phase - dph, phase + dph,
                         method)
