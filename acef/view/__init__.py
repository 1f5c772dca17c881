"""The live view of the simulated robot, for the person in the loop: web or native.

`open_view(view, loop, follower, person)` starts a view process (`acef.view.process`) and
returns a `LiveView` whose `publish(tick)` the session calls after every tick; it copies the
state into shared memory at most 60 times a second and never waits on the view. The view
draws the scene as the follower's model has it (a task's lights off: a dark scene), the EE
target as a ghost, the force cue as an arrow at the TCP, and a status panel.
"""

from acef.view.live import VIEWS, LiveView, choose_view, open_view
from acef.view.overlay import Status

__all__ = ["VIEWS", "LiveView", "Status", "choose_view", "open_view"]
