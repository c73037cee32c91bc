"""Drake LeafSystems of tpdrake."""

from tpdrake.drake.systems.ds_gmr import DsGmrParameters, DsGmrSystem

__all__ = ["DsGmrParameters", "DsGmrSystem"]
