"""The console scripts of the nodes that stop gracefully on SIGINT / SIGTERM (``record``, ``replay``,
``sim_bridge``, ``viewer``): each takes both signals first, before the node's module and its libraries
are imported, and hands the ones that came to :func:`elm_footstep.nodes.common.run_node`.

A SIGINT that arrives while Python imports a module raises KeyboardInterrupt there, and where that
happens inside the import system's own clean-up (a module lock's callback) Python prints "Exception
ignored" and goes on: the signal is lost and a recorder, fully started, ran on (a fault test, a 1 kHz
stream, both cores loaded: 2 of about 300 signals at 0.45-0.72 s after start). This module imports
nothing but ``signal`` and ``importlib`` before the handlers are in place.

``python -m elm_footstep.nodes.entry NODE [--ros-args ...]`` runs one of them the same way (NODE: ``record``,
``replay``, ``sim_bridge``, ``viewer``): what :mod:`elm_footstep.nodes.launcher` starts them with (the demo,
the benchmarks, the fault checks), where ``python -m elm_footstep.nodes.record`` would import the node's
libraries before its handlers exist.
"""
from __future__ import annotations


#: console script name -> node module, of the nodes that stop gracefully (``NodeSpec.graceful_stop``):
#: between callbacks (the recorder finishes its bag, the sim bridge writes its statistics, the viewer stops
#: its server)
GRACEFUL = {"record": "record", "replay": "replay", "sim_bridge": "sim", "viewer": "viewer"}


def _graceful(module: str) -> int:
    import signal

    early: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: early.append(signum))
    # the launcher starts a graceful node with both signals blocked (they stay pending through exec and
    # Python's start-up, where a KeyboardInterrupt could be lost as well): delivered here, to the handler
    signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))
    import importlib

    return importlib.import_module(f"elm_footstep.nodes.{module}").main(early_signals=early)


def record() -> int:
    return _graceful("record")


def replay() -> int:
    return _graceful("replay")


def sim_bridge() -> int:
    return _graceful("sim")


def viewer() -> int:
    return _graceful("viewer")


if __name__ == "__main__":
    import sys

    if len(sys.argv) < 2 or sys.argv[1] not in GRACEFUL:
        sys.stderr.write(f"usage: python -m elm_footstep.nodes.entry {{{','.join(GRACEFUL)}}} [--ros-args ...]\n")
        raise SystemExit(2)
    raise SystemExit(_graceful(GRACEFUL[sys.argv.pop(1)]))
