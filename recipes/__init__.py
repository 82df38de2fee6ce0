"""The paper's experiments as Hydra configs (``agrl recipe NAME``), packaged as ``agrl.recipes``."""
