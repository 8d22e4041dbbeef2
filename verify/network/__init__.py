"""Networks: the ReLU network N that approximates phi_u / u_scale, from its files.

:mod:`.core` holds the in-memory :class:`ReluNetwork` (read-only weights) and its reference forward
passes (floats and exact rationals); :mod:`.io` reads and writes the JSON format and dispatches to
the ONNX (:mod:`.onnx_io`) and torch (:mod:`.torch_io`) readers, whose libraries load only then;
:mod:`.train` trains a network on a model's phi_u (torch, imported only there).
"""

from verify.network.core import ReluNetwork, validate_network
from verify.network.io import load_network, save_network

__all__ = ["ReluNetwork", "validate_network", "load_network", "save_network"]
