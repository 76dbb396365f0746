"""The footms data model: bodies, joints, coordinates, markers, muscles (no math)."""
from .components import *  # noqa: F401,F403
from .functions import *  # noqa: F401,F403
from .model import Model, ModelError  # noqa: F401
