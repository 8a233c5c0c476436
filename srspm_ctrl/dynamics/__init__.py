"""Dynamics: the generic constrained-Lagrangian engine, its mappings, root tracking and the Model."""
