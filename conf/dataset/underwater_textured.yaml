# underwater_small's scenes, camera, waters, splits and exploration, with procedural noise textures
# on the seafloor and every obstacle (sim.scene.texture, uwrl/sim/textures.py). The default dataset of
# the depth experiments: on the flat-coloured underwater_small the warp with the true depth and pose
# beats a constant depth by only 0.0002 photometric error (24 train triplets, border padding: 0.0002
# against 0.0004; no warp 0.0013), so view synthesis had nothing to learn depth from.
defaults:
  - underwater_small
  - _self_

name: underwater_textured
sim:
  scene: {texture: true}
