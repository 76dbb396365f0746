"""The generic leg: scaling to a subject (OpenSim Scale Tool semantics) and attaching the foot."""
