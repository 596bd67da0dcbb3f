# The dev rooms: defaults are chosen here (benchmarks/suite.py). Each room is the scene config
# (conf/scene/room.yaml) at a seed, with `scene` overrides where it differs from it (none here).
split: dev
rooms:
  - {name: room, seed: 0, scene: {}}
  - {name: room, seed: 1, scene: {}}
  - {name: room, seed: 2, scene: {}}
