# The 21-class reduced set of the panoptic benchmarks (Panoptic Lifting, Contrastive Lift).
# Index in this list = class id; id 0 is void. `thing: true` marks countable classes.
name: panoptic21
void_id: 0
classes:
  - {id: 0, name: void, thing: false}
  - {id: 1, name: wall, thing: false}
  - {id: 2, name: floor, thing: false}
  - {id: 3, name: cabinet, thing: false}
  - {id: 4, name: bed, thing: true}
  - {id: 5, name: chair, thing: true}
  - {id: 6, name: sofa, thing: true}
  - {id: 7, name: table, thing: false}
  - {id: 8, name: door, thing: false}
  - {id: 9, name: window, thing: false}
  - {id: 10, name: counter, thing: false}
  - {id: 11, name: shelves, thing: false}
  - {id: 12, name: curtain, thing: false}
  - {id: 13, name: ceiling, thing: false}
  - {id: 14, name: refrigerator, thing: true}
  - {id: 15, name: television, thing: true}
  - {id: 16, name: person, thing: true}
  - {id: 17, name: toilet, thing: true}
  - {id: 18, name: sink, thing: true}
  - {id: 19, name: lamp, thing: false}
  - {id: 20, name: bag, thing: true}
  - {id: 21, name: otherprop, thing: false}
