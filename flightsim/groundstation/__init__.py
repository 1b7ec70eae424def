"""The ground station: one room for what times and watches a fleet in flight, over any MAVLink link.

- `release`: the phase lock on the hold circle and the release at the gate (pure rules);
- `keeper`: schedule keeping, the airspeed trim that holds each UAV to its schedule (pure rules);

Both flight engines (JSBSim and ArduPlane SITL) and `cmpio execute` use these rules; nothing else
holds a copy of them.
"""
