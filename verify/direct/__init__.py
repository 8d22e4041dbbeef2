"""The direct route on phi_u itself (no network): a box branch and bound with rigorous
enclosures and ray casting for the largest level (:mod:`.core`). The baseline of the network
route; its certificate is assembled in :mod:`verify.certify.direct`."""
