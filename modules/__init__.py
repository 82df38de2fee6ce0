"""Reusable TorchRL / TensorDict parts of agrl (importable alone as ``agrl.modules``)."""
