"""URDF arms in three dimensions through Pinocchio: the truth (:mod:`.arm`), loading
(:mod:`.urdf`) and the linear parameterisations the adaptive law needs (:mod:`.regressor`).

The names below are imported on first use (PEP 562), so that importing a pinocchio-free module
of this package (:mod:`.schema`, which every scenario's key check reads) does not import
Pinocchio (~55 ms) into a planar run.
"""

from importlib import import_module

#: the package's public names and the module each lives in
_HOMES = {
    "SpatialArm": "arm",
    "load_arm": "urdf",
    "Y_SL": "regressor",
    "Y_f": "regressor",
    "true_theta_d": "regressor",
    "nominal_theta_d": "regressor",
    "theta_f": "regressor",
}

__all__ = list(_HOMES)


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'visforce.spatial' has no attribute {name!r}")
    value = getattr(import_module(f"visforce.spatial.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
