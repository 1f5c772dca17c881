"""The link's sockets on 127.0.0.1: waiting on a socket wakes on arrival, not at the timeout."""

from __future__ import annotations

import socket
import threading
import time

import zmq

from acef.link.transport import drain, leader_socket, robot_socket, send, wait_readable

TIMEOUT_S = 30.0  # far beyond any wait here: a wait that ran out would take this long


def test_waiting_on_a_socket_wakes_when_a_message_arrives():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    context = zmq.Context()
    server = robot_socket(context, address)
    leader = leader_socket(context, address)
    try:
        assert not wait_readable(server, 0.05)  # nothing sent: it times out, saying so
        sender = threading.Timer(0.1, lambda: send(leader, b"hello"))
        sender.start()
        start = time.perf_counter()
        assert wait_readable(server, TIMEOUT_S)
        assert time.perf_counter() - start < TIMEOUT_S  # woken by the message
        sender.join()
        assert wait_readable(server, 0.0)  # waiting takes nothing in
        (frames,) = drain(server)
        assert frames[-1] == b"hello"
        assert not wait_readable(server, 0.0)
    finally:
        leader.close(linger=0)
        server.close(linger=0)
        context.term()
