"""Policy export for deployment: the deterministic actor of a checkpoint as TorchScript or ONNX, with its metadata.

Layer: above learn (it reads checkpoints), below eval (evaluate runs exported TorchScript policies).
"""
