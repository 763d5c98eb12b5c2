"""Analysis of designed loops, independent of the synthesis LMIs.

* :mod:`designer.analysis.norms` — H∞ / H2 norms that are provably not below the true value
  (verified Hamiltonian bracket; numpy/scipy only).
* :mod:`designer.analysis.loop` — robust Schur stability of the deployed sampled loop over a
  polytope: common / parameter-dependent Lyapunov LMIs verified in numpy, grid proofs with
  explicit bounds for non-affine (ZOH) families, refutation by an unstable member.
* :mod:`designer.analysis.data_certificate` — what the data support: the deployed loop with
  every full-order identified model, and the small-gain test against the uncertainty bound.
* :mod:`designer.analysis.margins` — classical figures of a discrete SISO loop broken at the
  plant input: gain, phase, delay and disk margins, verified peaks of S, T, KS, curves, poles.

Public names load lazily (``import designer.analysis.norms`` pulls in numpy and scipy only).
"""

from identification.lazy import lazy_exports

_LAZY = {
    "hinf_norm": "designer.analysis.norms",
    "hinf_norm_discrete": "designer.analysis.norms",
    "h2_norm": "designer.analysis.norms",
    "h2_norm_discrete": "designer.analysis.norms",
    "LoopCertificate": "designer.analysis.loop",
    "certify_vertices": "designer.analysis.loop",
    "certify_grid": "designer.analysis.loop",
    "sampled_loop_family": "designer.analysis.loop",
    "data_certificate": "designer.analysis.data_certificate",
    "DataCertificate": "designer.analysis.data_certificate",
    "LoopMargins": "designer.analysis.margins",
    "loop_margins": "designer.analysis.margins",
}

__all__ = sorted(_LAZY)

__getattr__ = lazy_exports(globals(), _LAZY)
