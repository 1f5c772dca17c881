"""The simulated world: the follower in its MuJoCo scene, contact forces, the cameras' snapshots,
the leader rigs and the tasks. What runs on it (demo, trials, sessions) is `acef.assembly`."""
