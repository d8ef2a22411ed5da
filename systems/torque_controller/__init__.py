"""The paper's switched controller for joint torques.

The supervisor picks one of three cases; in each, upper-layer LQR planners feed
lower-layer PID trackers, then the safety filter and the torque limits shape
[tau1, tau2].
"""
