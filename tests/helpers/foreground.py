"""Children that take Ctrl-C as a command started in a terminal's foreground does."""

import signal


def as_in_a_terminal() -> None:
    """``preexec_fn`` for a child sent SIGINT: Python's default disposition and an unblocked
    SIGINT, whatever the test process inherited. A test runner started in the background of
    a non-interactive shell (``make test &``) ignores SIGINT, its children inherit that
    across exec, and Python then installs no KeyboardInterrupt handler at all: in such runs
    these tests' children went on to their last frame."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
