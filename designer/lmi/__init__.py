"""Polytopic LMI synthesis: polytopes in a common well-conditioned basis, pole regions (s-plane
specifications and their z-plane images), mixed H2/H∞ state feedback and observers in continuous
and discrete time, gain bounds, certification and verified infeasibility diagnostics.

Modules: :mod:`.polytope`, :mod:`.regions`, :mod:`.objective`, :mod:`.problem` (the cvxpy
LMIs), :mod:`.solve` (solves, bases, fallbacks, gain stage), :mod:`.certify`, :mod:`.results`,
:mod:`.statefeedback`, :mod:`.observer`, :mod:`.diagnostics`, :mod:`.plant_file`, and the
public facade :mod:`.synthesis`.
"""
