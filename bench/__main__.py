"""``python -m bench``: the CLI of :mod:`bench.cli`. SIGINT and SIGTERM are held from the first
line: a stop that comes while the packages load or a run starts (seconds) is handed to the command
instead of ending it with a traceback (``bench run`` stops at its first chance and still exports;
the other commands exit 130)."""

import signal


def _main() -> int:
    held: list[int] = []

    def hold(signum, frame) -> None:
        held.append(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, hold)
    from bench.cli import main

    return main(held_signals=held)


raise SystemExit(_main())
