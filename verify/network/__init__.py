"""Networks: the in-memory ReLU network, its reference forward pass, readers and writers."""

from verify.network.core import ReluNetwork, validate_network
from verify.network.io import load_network, save_network

__all__ = ["ReluNetwork", "validate_network", "load_network", "save_network"]
