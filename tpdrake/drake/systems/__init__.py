"""Drake LeafSystems of tpdrake."""

from tpdrake.drake.systems.ds_gmr import DsGmrParameters, DsGmrSystem, TaskConditioning

__all__ = ["DsGmrParameters", "DsGmrSystem", "TaskConditioning"]
