"""The ArduPlane SITL flight engine: the real ArduPlane flight code flies the mission files.

`engine.fly_sitl` (outside the network namespace) prepares a job from the plan folder, runs
`worker` inside a private loopback-only network namespace, and turns what the vehicles did into the
same traces, checks and `flight.json` as the JSBSim engine.
"""
