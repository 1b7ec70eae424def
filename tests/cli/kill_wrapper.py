"""Run the cmpio command line with two test seams (used by tests/cli/test_kill_cli.py, never by cmpio):

  python -m tests.cli.kill_wrapper record FLIGHT.pkl 0 -- fly DIR ...   the real flight, its result pickled
  python -m tests.cli.kill_wrapper replay FLIGHT.pkl K -- fly DIR ...   the pickled flight instead of JSBSim,
                                                                        and SIGKILL at the K-th rename/unlink
  python -m tests.cli.kill_wrapper none - K -- replay DIR               only the SIGKILL at the K-th call

K = 0 never kills. With `replay` a flight's whole write phase (the renames of its files, flight.json last,
the removal of stale files, the manifest) takes a second, so a kill can be placed at every one of its
file operations instead of at random wall-clock moments of a minute-long flight.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys


def main() -> None:
    mode, pkl, kill_at, sep, *argv = sys.argv[1:]
    assert sep == "--"
    kill_at = int(kill_at)
    if mode in ("record", "replay"):
        import flightsim.jsbsim_engine as engine

        real_fly = engine._fly
        if mode == "record":

            def fly(*args, **kwargs):
                result = real_fly(*args, **kwargs)
                with open(pkl, "wb") as fh:
                    pickle.dump(result, fh)
                return result
        else:
            with open(pkl, "rb") as fh:
                cached = pickle.load(fh)

            def fly(*args, **kwargs):
                return cached

        engine._fly = fly
    calls = [0]

    def counted(real):
        def op(*args, **kwargs):
            calls[0] += 1
            if calls[0] == kill_at:
                os.kill(os.getpid(), signal.SIGKILL)
            return real(*args, **kwargs)

        return op

    os.replace = counted(os.replace)
    os.unlink = counted(os.unlink)
    from cmpio.cli import main as cmpio_main

    sys.argv = ["cmpio", *argv]
    try:
        cmpio_main()
    finally:
        print(f"file operations: {calls[0]}", file=sys.stderr)


if __name__ == "__main__":
    main()
