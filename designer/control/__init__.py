"""Observers (HOSM state-disturbance, drift, ESO) and control laws (chain gains, RFL, SOSM, SMC).

* :mod:`designer.control.observers` — :class:`StateDisturbanceObserver` (thesis eq. 4.3.1),
  :class:`DriftObserver` (eq. 3.3.1), :class:`ExtendedStateObserver` (ADRC), default gains,
  :func:`estimate_lipschitz`.
* :mod:`designer.control.laws` — :func:`chain_gains`, :func:`chain_lqr`, :func:`fit_chain`,
  :func:`choose_relative_degree`, :func:`rfl_section` / :func:`rfl_controller` (the deployable
  RFL is :class:`designer.runtime.Controller`), :class:`SmoothTwistingController` (eq. 3.3.5),
  sliding-mode baselines.
* :mod:`designer.control.pid` — :class:`PidGains`, :func:`simc` / :func:`amigo` rules,
  :func:`tune_pid` (robust PID(F) over a set of plants, Hast et al. 2013), :func:`pid_step`.

Submodules are imported on demand (this package imports nothing heavy by itself).
"""
