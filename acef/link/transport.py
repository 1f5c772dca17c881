"""The link's sockets: ZeroMQ over TCP, never blocking, never queueing the past.

One connection carries both directions: the leader's DEALER talks to the robot's ROUTER, so
the robot knows who commands it and answers only that peer. The leader's socket queues
nothing while disconnected (`IMMEDIATE`): a command that cannot leave now is dropped and
counted, never delivered late. Both sides read everything that has arrived and keep the
newest (`drain`); a side that would sleep waits on its socket instead (`wait_readable`), so
that what arrives is taken in, and stamped, when it arrives. Messages above `TRANSPORT_LIMIT`
are refused by ZeroMQ itself, which drops that connection; below it, `acef.link.messages`
refuses what it does not accept.
"""

from __future__ import annotations

import re
import select
import time

import zmq

from acef.errors import DeviceError, InputError

HWM = 100  # messages ZeroMQ buffers per direction before dropping new ones (0.1 s at 1 kHz)
TRANSPORT_LIMIT = 1 << 16  # bytes
RECONNECT_S = 0.05
DRAIN_LIMIT = 1000  # messages read per call: bounds the time one read takes
ADDRESS = re.compile(r"^tcp://(?P<host>[^:/\s]+|\[[0-9a-fA-F:]+\]):(?P<port>\d{1,5})$")


def check_address(address: str, what: str = "address") -> str:
    """`tcp://HOST:PORT`, or an `InputError` naming the form."""
    match = ADDRESS.match(address)
    if not match or not 0 < int(match["port"]) < 65536:
        raise InputError(f"{what} {address!r} is not tcp://HOST:PORT (e.g. "
                         "tcp://192.168.1.20:5555, or tcp://127.0.0.1:5555 on one machine)")
    return address


def _common(socket: zmq.Socket) -> zmq.Socket:
    socket.setsockopt(zmq.LINGER, 0)
    socket.setsockopt(zmq.SNDHWM, HWM)
    socket.setsockopt(zmq.RCVHWM, HWM)
    socket.setsockopt(zmq.MAXMSGSIZE, TRANSPORT_LIMIT)
    socket.setsockopt(zmq.TCP_KEEPALIVE, 1)
    return socket


def leader_socket(context: zmq.Context, address: str) -> zmq.Socket:
    """The leader's end, connecting to the robot server (and reconnecting by itself)."""
    check_address(address, "follower address")  # before a socket exists: an open one would
    socket = _common(context.socket(zmq.DEALER))  # block the context's term()
    socket.setsockopt(zmq.IMMEDIATE, 1)
    socket.setsockopt(zmq.RECONNECT_IVL, int(RECONNECT_S * 1e3))
    socket.setsockopt(zmq.RECONNECT_IVL_MAX, int(4 * RECONNECT_S * 1e3))
    socket.connect(address)
    return socket


def robot_socket(context: zmq.Context, address: str) -> zmq.Socket:
    """The robot server's end, listening on `address`."""
    check_address(address, "bind address")
    socket = _common(context.socket(zmq.ROUTER))
    try:
        socket.bind(address)
    except zmq.ZMQError as exc:
        socket.close()
        raise DeviceError(f"cannot listen on {address}: {exc.strerror}; is another robot "
                          "server running there? pick another port, or an address of this "
                          "machine (tcp://0.0.0.0:PORT listens on all)") from None
    return socket


def send(socket: zmq.Socket, *frames: bytes) -> bool:
    """Send now or drop: False when the peer is gone or its queue is full."""
    try:
        if len(frames) == 1:
            socket.send(frames[0], zmq.NOBLOCK)
        else:
            socket.send_multipart(frames, zmq.NOBLOCK)
    except zmq.Again:
        return False
    return True


def drain(socket: zmq.Socket) -> list[list[bytes]]:
    """Every message that has arrived (up to `DRAIN_LIMIT`), oldest first, without waiting."""
    out = []
    while len(out) < DRAIN_LIMIT and socket.getsockopt(zmq.EVENTS) & zmq.POLLIN:
        out.append(socket.recv_multipart(zmq.NOBLOCK))  # cheaper than a failing recv
    return out


def wait_readable(socket: zmq.Socket, seconds: float) -> bool:
    """Wait at most `seconds` (finer than ZeroMQ's millisecond poll) for a message to read."""
    deadline = time.perf_counter() + seconds
    fd = socket.getsockopt(zmq.FD)  # edge-triggered: it wakes us; EVENTS says what is there
    while True:
        if socket.getsockopt(zmq.EVENTS) & zmq.POLLIN:
            return True
        left = deadline - time.perf_counter()
        if left <= 0:
            return False
        select.select([fd], [], [], left)
