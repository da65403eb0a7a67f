"""The fleet over Eclipse Zenoh: agent, simulator and dispatcher processes; the Zenoh dry run.

Modules: `agent_node` (a vehicle agent as a process), `sim_node` (the world, lockstep), `dispatcher`
(missions, start, following, re-timing, losses), `zenoh_dryrun` (all of them on loopback),
`faults` (`--fault` specs), `compact` (command frames for the acoustic link), `retiming`,
`collab` (formation keeping), `wire` (decode / validate / count).
"""
