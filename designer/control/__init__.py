"""Observers (HOSM state-disturbance, drift, ESO) and control laws (chain gains, RFL, SOSM, SMC)."""
