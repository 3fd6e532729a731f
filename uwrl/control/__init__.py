"""Low-level controllers that sit between a task's commands and a vehicle's thrusters.

They live outside the envs (a task picks one and configures it) and outside the simulators (they
read a state and write thruster commands, whatever integrates the vehicle).
"""
from uwrl.control.velocity import ControllerGains, VelocityController

__all__ = ["ControllerGains", "VelocityController"]
