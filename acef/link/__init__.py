"""The link between the leader PC and the robot PC: the follower as a server on the network.

Where things run, and why:

- **Leader PC**: the leader, the retargeting, the **IK** and the force cue, in one loop at
  ≥ 500 Hz. The cue is Δee = EE target − follower TCP, rendered every tick from the newest
  follower state that has arrived; the loop never waits for the network (`LinkFollower`
  sends and reads without blocking, latest wins). The IK stays here because its target is
  the leader's and its output, joint targets, is what the robot's controller tracks: the
  stream is the same as in-process, and the robot PC needs no leader-side state.
- **Robot PC**: the **soft controller** (PD + inverse dynamics) at the robot's own rate
  (1 kHz in simulation; a real robot's own servo), on fresh joint state. It cannot run
  across a network: a late state in a 1 kHz torque loop destabilises it. The robot PC also
  owns the robot's safety: it holds when commands stop (`acef.link.engage`), whatever the
  leader PC does.

Messages (`messages`) are msgpack, versioned, sequenced and stamped (never pickle); the
transport (`transport`) is ZeroMQ DEALER/ROUTER over TCP. `server.RobotServer` drives a
`backend.RobotBackend`; `client.LinkFollower` is the loop's `Follower`; `watchdog` is the
leader's side of the safety, `engage` the robot's; `proxy` injects faults for tests.
"""

from acef.link.backend import RobotBackend
from acef.link.client import LinkFollower
from acef.link.engage import EngageConfig
from acef.link.server import RobotServer

__all__ = ["EngageConfig", "LinkFollower", "RobotBackend", "RobotServer"]
