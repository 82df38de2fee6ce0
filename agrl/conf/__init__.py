"""Hydra configs of agrl (a package so that Hydra finds them in an installed agrl)."""
