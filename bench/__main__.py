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

    code = main(held_signals=held)
    # The work is done and written. The interpreter's shutdown puts Python-level handlers back to
    # the default action and then tears down torch and the rest for up to a second: a signal then
    # would end a finished command as killed (-15, -2). Ignored handlers are left as they are.
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
    return code


raise SystemExit(_main())
