# The test2 rooms, drawn by conf/suite/rule.yaml (benchmarks/suite.py draw): report here, never tune (from the described stand-ins on).
split: test2
rooms:
- name: test2
  seed: 300
  scene:
    room:
      size:
      - 7.5
      - 6.1
      - 2.6
    counts:
      door: 1
      window: 2
      bed: 3
      sofa: 1
      counter: 0
      cabinet: 3
      shelves: 0
      refrigerator: 0
      toilet: 2
      sink: 2
      television: 2
      table: 2
      chair: 5
      lamp: 2
      bag: 4
      void: 4
    lighting:
      positions:
      - - 0.394
        - 0.357
        - 0.95
      - - 0.771
        - 0.678
        - 0.845
      - - 0.423
        - 0.769
        - 0.642
      intensities:
      - 0.842
      - 0.697
      - 0.6
    render:
      ambient: 0.258
- name: test2
  seed: 301
  scene:
    room:
      size:
      - 6.2
      - 6.3
      - 2.5
    counts:
      door: 1
      window: 1
      bed: 1
      sofa: 1
      counter: 1
      cabinet: 2
      shelves: 1
      refrigerator: 0
      toilet: 2
      sink: 3
      television: 2
      table: 1
      chair: 4
      lamp: 1
      bag: 4
      void: 2
    lighting:
      positions:
      - - 0.305
        - 0.314
        - 0.95
      - - 0.704
        - 0.715
        - 0.95
      - - 0.423
        - 0.792
        - 0.698
      intensities:
      - 0.903
      - 0.906
      - 0.498
    render:
      ambient: 0.163
- name: test2
  seed: 302
  scene:
    room:
      size:
      - 7.3
      - 6.8
      - 2.6
    counts:
      door: 1
      window: 1
      bed: 2
      sofa: 2
      counter: 1
      cabinet: 1
      shelves: 0
      refrigerator: 0
      toilet: 1
      sink: 3
      television: 1
      table: 3
      chair: 4
      lamp: 2
      bag: 2
      void: 2
    lighting:
      positions:
      - - 0.245
        - 0.372
        - 0.884
      - - 0.78
        - 0.714
        - 0.93
      - - 0.42
        - 0.941
        - 0.528
      intensities:
      - 1.35
      - 0.707
      - 0.606
    render:
      ambient: 0.171
- name: test2
  seed: 303
  scene:
    room:
      size:
      - 7.9
      - 6.2
      - 2.8
    counts:
      door: 1
      window: 2
      bed: 1
      sofa: 1
      counter: 2
      cabinet: 1
      shelves: 0
      refrigerator: 1
      toilet: 2
      sink: 2
      television: 2
      table: 3
      chair: 3
      lamp: 1
      bag: 3
      void: 4
    lighting:
      positions:
      - - 0.283
        - 0.335
        - 0.932
      - - 0.653
        - 0.591
        - 0.938
      - - 0.436
        - 0.778
        - 0.595
      intensities:
      - 0.908
      - 1.103
      - 0.611
    render:
      ambient: 0.288
- name: test2
  seed: 304
  scene:
    room:
      size:
      - 7.6
      - 6.2
      - 2.5
    counts:
      door: 0
      window: 1
      bed: 1
      sofa: 3
      counter: 0
      cabinet: 2
      shelves: 2
      refrigerator: 1
      toilet: 3
      sink: 3
      television: 1
      table: 2
      chair: 4
      lamp: 1
      bag: 3
      void: 3
    lighting:
      positions:
      - - 0.201
        - 0.288
        - 0.875
      - - 0.685
        - 0.656
        - 0.842
      - - 0.551
        - 0.82
        - 0.566
      intensities:
      - 1.42
      - 1.146
      - 0.562
    render:
      ambient: 0.21
