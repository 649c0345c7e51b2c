"""Helpers for tests that run the command line in a child process."""

import signal


def sigint_as_in_a_terminal() -> None:
    """``preexec_fn`` for a child that a test stops with Ctrl-C: SIGINT delivered and handled
    by default, as for a command typed at a terminal. A test runner started in the
    background (``make test &`` in a shell without job control) has SIGINT ignored, and a
    library thread may have it blocked; both are inherited across exec, and Python keeps an
    inherited SIG_IGN, so without this the child never sees the signal the test sends."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
