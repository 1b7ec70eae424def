"""The flight domain's error type."""


class FlightError(ValueError):
    """A flight cannot be set up (missing files, unknown aircraft, bad option); the message is one line.

    Things that go wrong *during* a flight (terrain contact, stall, a waypoint never reached) are not
    errors: they are failed checks in the flight report."""
