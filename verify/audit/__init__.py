"""Auditing a network trained elsewhere (JSON, ONNX, torch) against a model: output range,
regions, Lipschitz constant, stable neurons, certified epsilon and a claim decided with a
kernel-checked proof or a re-evaluated counterexample (:mod:`.core`)."""
