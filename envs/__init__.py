"""The robots of agrl as batched TorchRL environments (importable as ``agrl.envs``)."""
