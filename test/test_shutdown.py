"""The shared SIGINT/SIGTERM handling of the nodes and the recorder (no ROS needed)."""

import os
import signal

import pytest

from ssmr_ros.shutdown import StopRequest


@pytest.fixture
def restore_handlers():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, h in saved.items():
        signal.signal(s, h)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_first_signal_is_a_request_second_one_leaves_now(restore_handlers, sig):
    stop = StopRequest()
    assert not stop
    stop.install()
    assert not stop
    os.kill(os.getpid(), sig)  # handled by the main thread before kill returns to Python code
    assert stop and stop.signal == signal.Signals(sig).name
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), sig)
