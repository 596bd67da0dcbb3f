# The dev_drawn rooms, drawn by conf/suite/rule.yaml (benchmarks/suite.py draw): tune here: dev rooms of the test rooms' distribution.
split: dev_drawn
rooms:
- name: drawn
  seed: 200
  scene:
    room:
      size:
      - 9.2
      - 5.6
      - 2.9
    counts:
      door: 1
      window: 1
      bed: 3
      sofa: 1
      counter: 2
      cabinet: 3
      shelves: 2
      refrigerator: 0
      toilet: 2
      sink: 2
      television: 1
      table: 1
      chair: 3
      lamp: 2
      bag: 3
      void: 3
    lighting:
      positions:
      - - 0.393
        - 0.4
        - 0.888
      - - 0.629
        - 0.614
        - 0.945
      - - 0.573
        - 0.798
        - 0.611
      intensities:
      - 0.796
      - 1.152
      - 0.502
    render:
      ambient: 0.203
- name: drawn
  seed: 201
  scene:
    room:
      size:
      - 6.8
      - 6.8
      - 2.5
    counts:
      door: 2
      window: 1
      bed: 2
      sofa: 1
      counter: 0
      cabinet: 1
      shelves: 0
      refrigerator: 0
      toilet: 3
      sink: 3
      television: 3
      table: 3
      chair: 4
      lamp: 3
      bag: 4
      void: 4
    lighting:
      positions:
      - - 0.355
        - 0.395
        - 0.943
      - - 0.656
        - 0.734
        - 0.95
      - - 0.524
        - 0.855
        - 0.568
      intensities:
      - 0.935
      - 0.636
      - 0.41
    render:
      ambient: 0.154
- name: drawn
  seed: 202
  scene:
    room:
      size:
      - 8.2
      - 7.3
      - 2.5
    counts:
      door: 1
      window: 3
      bed: 2
      sofa: 3
      counter: 0
      cabinet: 1
      shelves: 1
      refrigerator: 0
      toilet: 2
      sink: 1
      television: 3
      table: 1
      chair: 4
      lamp: 1
      bag: 3
      void: 2
    lighting:
      positions:
      - - 0.329
        - 0.347
        - 0.946
      - - 0.789
        - 0.697
        - 0.95
      - - 0.579
        - 0.808
        - 0.537
      intensities:
      - 1.374
      - 1.042
      - 0.491
    render:
      ambient: 0.288
