"""Prediction: pure numpy math, never the mesh kernel.

Every function here works on floats or numpy arrays alike, so a sweep evaluates a whole grid
of designs in one call.
"""
