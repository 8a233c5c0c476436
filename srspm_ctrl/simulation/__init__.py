"""Simulations: the plant, integrators, free fall, closed loops, inverse dynamics along a motion, results."""
