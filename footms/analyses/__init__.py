"""Analyses on footms models: moment arms, IK, ID, partial GRF, SO, power."""
