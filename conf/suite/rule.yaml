# How the drawn rooms are made, fixed before any test room was scored: `benchmarks/suite.py draw
# --split S` writes conf/suite/S.yaml from it, and tests/test_suite.py checks that each file is this
# rule's draw. Each room i takes numpy's default_rng([rule_seed, seed_i]); a draw whose layout
# cannot be placed (LayoutError) is drawn again from the same generator, at most `redraws` times.
rule_seed: 20261218
splits:  # split -> its rooms' name and scene seeds (no two splits, dev included, share a room)
  # spent: scored with the stand-ins built from the prompts (realistic_lseg, realistic_sam) up to issue 44
  test: {name: test, seeds: [100, 101, 102, 103, 104], use: "spent (the stand-ins built from the prompts); report on test2"}
  test2: {name: test2, seeds: [300, 301, 302, 303, 304], use: "report here, never tune (from the described stand-ins on)"}
  dev_drawn: {name: drawn, seeds: [200, 201, 202], use: "tune here: dev rooms of the test rooms' distribution"}
redraws: 10
size:  # metres, uniform, rounded to 0.1
  x: [6.0, 9.5]
  y: [5.0, 7.5]
  z: [2.5, 3.0]
count_delta: [-1, 1]  # each count of conf/scene/room.yaml moves by a uniform integer in this range (never below 0)
at_least_one: [bed, chair, sofa, television, toilet, sink, bag]  # things the room keeps at least one of
light_intensity_scale: [0.7, 1.3]  # each light's intensity, times a uniform factor
light_position_jitter: 0.1  # each light's position (fractions of the room) moves by up to this, kept in [0.1, 0.95]
ambient: [0.15, 0.3]  # uniform
