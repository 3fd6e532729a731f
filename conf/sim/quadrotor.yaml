# The quadrotor backend (uwrl.sim.quadrotor): a batched rotor model at physics_hz, a PyBullet body
# for contacts and the camera; airframes in uwrl/sim/assets/quadrotors/ (sources in each file).
defaults:
  - /schema/sim/quadrotor@_here_
  - _self_
airframe: cf2x
physics_hz: 240.0
control_hz: 48.0
# Camera renderer: pybullet (TinyRenderer: RGB, depth, segmentation; the reference) or raycast
# (uwrl/sim/raycast.py: depth, range and ids in closed form from the forest/corridor shapes, no RGB).
renderer: pybullet
# raycast's backend: numba (compiled kernel, the same images bit for bit), numpy, torch (on raycast_device),
# or auto (numba if installed, else numpy; torch, per frame slower than numba, only by name)
raycast_backend: auto
# where the torch backend renders: the run's device (auto | cpu | cuda | cuda:N)
raycast_device: ${oc.select:device,cpu}
