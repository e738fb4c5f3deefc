"""occwm's Python side: sequence files, metrics, importers and the PyTorch reference model."""
