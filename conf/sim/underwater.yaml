defaults:
  - /schema/sim/underwater@_here_
  - _self_

# Camera renderer: pybullet (TinyRenderer: RGB, depth, segmentation; the reference) or raycast
# (uwrl/sim/raycast.py: depth, range, ids and transmission in closed form, no RGB).
renderer: pybullet
# raycast's backend: numba (compiled kernel, the same images bit for bit), numpy, torch (on raycast_device),
# or auto (numba if installed, else numpy; torch, per frame slower than numba, only by name)
raycast_backend: auto
# where the torch backend renders: the run's device (auto | cpu | cuda | cuda:N)
raycast_device: ${oc.select:device,cpu}
