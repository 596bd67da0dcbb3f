# The test rooms, drawn by conf/suite/rule.yaml (benchmarks/suite.py draw): spent (the stand-ins built from the prompts); report on test2.
split: test
rooms:
- name: test
  seed: 100
  scene:
    room:
      size:
      - 9.4
      - 7.2
      - 2.5
    counts:
      door: 0
      window: 3
      bed: 3
      sofa: 1
      counter: 1
      cabinet: 2
      shelves: 2
      refrigerator: 1
      toilet: 2
      sink: 3
      television: 1
      table: 2
      chair: 5
      lamp: 3
      bag: 3
      void: 4
    lighting:
      positions:
      - - 0.237
        - 0.247
        - 0.85
      - - 0.691
        - 0.677
        - 0.923
      - - 0.589
        - 0.764
        - 0.684
      intensities:
      - 1.063
      - 0.878
      - 0.471
    render:
      ambient: 0.153
- name: test
  seed: 101
  scene:
    room:
      size:
      - 6.8
      - 6.6
      - 2.8
    counts:
      door: 2
      window: 2
      bed: 2
      sofa: 2
      counter: 0
      cabinet: 1
      shelves: 0
      refrigerator: 0
      toilet: 1
      sink: 3
      television: 3
      table: 1
      chair: 4
      lamp: 2
      bag: 4
      void: 2
    lighting:
      positions:
      - - 0.248
        - 0.34
        - 0.889
      - - 0.803
        - 0.652
        - 0.943
      - - 0.492
        - 0.833
        - 0.565
      intensities:
      - 1.025
      - 1.042
      - 0.447
    render:
      ambient: 0.253
- name: test
  seed: 102
  scene:
    room:
      size:
      - 6.9
      - 6.6
      - 2.7
    counts:
      door: 2
      window: 2
      bed: 2
      sofa: 1
      counter: 1
      cabinet: 1
      shelves: 1
      refrigerator: 0
      toilet: 1
      sink: 2
      television: 2
      table: 1
      chair: 5
      lamp: 1
      bag: 2
      void: 2
    lighting:
      positions:
      - - 0.316
        - 0.385
        - 0.895
      - - 0.77
        - 0.723
        - 0.883
      - - 0.468
        - 0.925
        - 0.559
      intensities:
      - 0.797
      - 0.819
      - 0.491
    render:
      ambient: 0.233
- name: test
  seed: 103
  scene:
    room:
      size:
      - 6.3
      - 6.0
      - 2.8
    counts:
      door: 0
      window: 2
      bed: 1
      sofa: 2
      counter: 0
      cabinet: 2
      shelves: 1
      refrigerator: 0
      toilet: 2
      sink: 2
      television: 3
      table: 3
      chair: 5
      lamp: 2
      bag: 4
      void: 3
    lighting:
      positions:
      - - 0.37
        - 0.352
        - 0.906
      - - 0.62
        - 0.595
        - 0.868
      - - 0.509
        - 0.873
        - 0.687
      intensities:
      - 1.352
      - 0.643
      - 0.484
    render:
      ambient: 0.166
- name: test
  seed: 104
  scene:
    room:
      size:
      - 7.6
      - 7.5
      - 2.6
    counts:
      door: 1
      window: 3
      bed: 2
      sofa: 1
      counter: 1
      cabinet: 2
      shelves: 0
      refrigerator: 0
      toilet: 2
      sink: 3
      television: 1
      table: 1
      chair: 3
      lamp: 3
      bag: 2
      void: 4
    lighting:
      positions:
      - - 0.339
        - 0.357
        - 0.844
      - - 0.773
        - 0.574
        - 0.95
      - - 0.571
        - 0.75
        - 0.559
      intensities:
      - 1.201
      - 1.168
      - 0.516
    render:
      ambient: 0.171
