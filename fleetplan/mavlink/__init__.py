"""MAVLink vehicles in the fleet (ArduSub and other MAVLink autopilots).

`mission_items` turns a vehicle's plan into the MISSION_ITEM_INT list (the same items as the
`NAME.waypoints` export); `link` opens a pymavlink connection and finds the vehicle;
`upload` runs the mission protocol from the ground side (upload, download, verify, clear);
`download` saves what a vehicle holds as QGC WPL 110; `telemetry` turns the vehicle's stream
into the fleet's nav and status reports on Zenoh; `bridge` ties them together for one vehicle
in a dispatch; `vehicle` is a simulated MAVLink vehicle for dry runs and tests;
`world_vehicle` serves a vehicle of the simulator's world over MAVLink (`fleetplan sim --mavlink`).

MAVLink 2 is needed (MISSION_ITEM_INT with mission_type): pymavlink reads MAVLINK20 from the
environment when `mavutil` is first imported, so it is set here, before any module of ours
imports pymavlink.
"""

import os

os.environ.setdefault("MAVLINK20", "1")
