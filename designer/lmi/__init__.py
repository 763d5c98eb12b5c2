"""Polytopic LMI synthesis: polytopes, pole regions, mixed H2/H∞ state feedback, certification."""
