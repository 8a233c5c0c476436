"""Rotations, Gibbs vectors and CasADi helpers used by every layer (no model knowledge)."""
