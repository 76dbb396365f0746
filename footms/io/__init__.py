"""footms.io: readers and writers for OpenSim files (.trc, .mot/.sto, ExternalLoads .xml, .osim).

Each submodule does one job; import from the submodule, e.g.
``from footms.io.trc import read_trc``. Bad input raises
:class:`footms.io.errors.FootmsInputError` naming the file, the item and the fix.
"""
from footms.io.errors import FootmsInputError

__all__ = ["FootmsInputError"]
