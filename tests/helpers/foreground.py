"""Children that take Ctrl-C as a command started in a terminal's foreground does."""

import signal


def as_in_a_terminal() -> None:
    """``preexec_fn`` for a child sent SIGINT: Python's default disposition and an unblocked
    SIGINT, whatever the test process inherited or set (a test runner started in the
    background ignores SIGINT, and its children inherit that across exec)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
