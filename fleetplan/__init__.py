"""fleetplan: plan and run a magnetic signature survey of a surface ship with a formation of AUVs."""

import os

# MAVLink 2 (MISSION_ITEM_INT with mission_type): pymavlink picks its wire protocol from the
# environment when `mavutil` is first imported, by whichever module imports it first, so it is
# settled here, before any part of fleetplan (exports, the MAVLink bridge) can import pymavlink.
os.environ.setdefault("MAVLINK20", "1")

__version__ = "0.1.0"
