"""footms: personalized five-segment foot musculoskeletal models, OpenSim-compatible."""
__version__ = "0.1.0"
