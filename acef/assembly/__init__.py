"""What a command assembles from the parts: the simulated teleoperation (`build_sim_teleop`),
`acef teleop`'s sessions on real or remote followers, the robot server's backends, the keyboard
person, the demo, cue scenarios, task trials and their outcomes, and the benches built on them."""
