"""Data shipped with footms: the embedded generic model.

``models/gait2392.osim`` is Gait2392 (Delp S.L., Loan J.P., Hoy M.G.,
Zajac F.E., Topp E.L., Rosen J.M., Thelen D.G., Anderson F.C., Seth A.;
CC BY 3.0), converted from OpenSim's gait2392_thelen2003muscle.osim by
footms' own .osim importer (``footms model import``). See models/CREDITS.md.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["EMBEDDED_MODELS", "embedded_model_path", "resolve_model"]

_HERE = Path(__file__).resolve().parent
EMBEDDED_MODELS = {"gait2392": _HERE / "models" / "gait2392.osim"}


def embedded_model_path(name: str = "gait2392") -> Path:
    """Path of an embedded model (``gait2392``)."""
    if name not in EMBEDDED_MODELS:
        raise KeyError(f"no embedded model '{name}'; embedded: {', '.join(EMBEDDED_MODELS)}")
    return EMBEDDED_MODELS[name]


def resolve_model(spec: str | Path | None) -> Path:
    """A model path from a file path or an embedded model name (default gait2392)."""
    if spec is None or str(spec) in EMBEDDED_MODELS:
        return embedded_model_path(str(spec) if spec else "gait2392")
    return Path(spec)
