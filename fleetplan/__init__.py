"""fleetplan: plan and run a magnetic signature survey of a surface ship with a formation of AUVs."""

__version__ = "0.1.0"
