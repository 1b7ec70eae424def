"""The ArduPlane SITL flight engine: the real ArduPlane flight code flies the mission files.

`engine.fly_sitl` (outside the network namespace) prepares a job from the plan folder, runs
`worker` inside a private loopback-only network namespace, and hands over what the vehicles did: the
same traces as the JSBSim engine's, SITL's findings and a new folder with the logs. The checks,
`flight.json` and `DIR/ardupilot/` are made above the engine (flightsim/fly.py, flightsim/sitl_report.py).
"""
