"""Re-export of :mod:`srl_planner.core.params` (its home); kept so existing imports work."""

from .core.params import (  # noqa: F401
    DEFAULT_PARAMS_FILE,
    ArmParams,
    HydraulicParams,
    LimitParams,
    LineParams,
    LoadParams,
    MountParams,
    Provenance,
    SrlParams,
    load_params,
)

__all__ = [
    "ArmParams",
    "LimitParams",
    "MountParams",
    "HydraulicParams",
    "LineParams",
    "LoadParams",
    "SrlParams",
    "Provenance",
    "load_params",
    "DEFAULT_PARAMS_FILE",
]
