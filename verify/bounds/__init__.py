"""Pre-activation bounds of a network over a box: interval arithmetic with outward rounding and
LP tightening over the triangle relaxation with safe (dual-derived) bounds (:mod:`.core`).
From :mod:`verify.network`; used by the encodings, regions, level and epsilon stages."""
