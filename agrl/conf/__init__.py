"""Hydra configs of agrl (a package so that Hydra finds them in an installed agrl). Importing it
registers their schemas (:mod:`agrl.conf.schema`) in Hydra's ConfigStore, and moves the
launcher plugins' configs where agrl's ``hydra/launcher/*.yaml`` extend them
(:func:`agrl.launchers.register_launcher_schemas`)."""

from agrl.conf import schema  # noqa: F401
from agrl.launchers import register_launcher_schemas

register_launcher_schemas()
