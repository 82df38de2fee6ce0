"""Hydra configs of agrl (a package so that Hydra finds them in an installed agrl). Importing it
registers their schemas (:mod:`agrl.conf.schema`) in Hydra's ConfigStore."""

from agrl.conf import schema  # noqa: F401
