# pvlff-eval: render, segment and score a trained field, and the 2D teachers alone as a baseline.
defaults:
  - paths: default
  - hydra: default
  - trained_run: default
  - instances: hdbscan
  - _self_

task_name: eval
output_dir: ${hydra:runtime.output_dir}
instance_level: 0  # the instances scored: 0, the finest (the leaves); higher: coarser, up the cluster tree
semantics: auto  # auto: score classes when the run's teacher has a text side; true: require it; false: skip
prompts:
  source: classes  # classes (the scene's class names), file or list
  # source=file: phrases one a line, `class: phrase, phrase` making several phrases one class
  # (conf/prompts/*_synonyms.txt), or a label-map CSV in the published layout id,prompt,evaluated,type
  # (conf/prompts/replica_label_map.csv: only its evaluated classes are scored)
  file: null
  words: []  # for source=list, phrases or groups, e.g. prompts.words='[couch,"a place to sleep","sofa: couch, settee"]'
  class_map: null  # a label map's dataset ids -> the scene's classes (conf/classes/maps/*.csv); null: the run's reader's class map where it has one, else prompt names must be class names
  max: 1024  # more prompts than this are refused (each is a similarity per pixel and view)
denoise:  # classes denoised inside the instances (src/pvlff/inference/panoptic.py, Denoising)
  method: majority  # majority (vote of classes in each instance) or similarity (mean prompt similarity)
  scope: all  # all: every pixel takes its instance's class (published); things: only pixels of a raw thing class do, stuff keeps its raw class
  min_share: 0.1  # a raw class holding at least this share of an instance keeps its pixels there (a cluster straddling two objects keeps both), smaller shares take the instance's class; 1: every pixel takes it (published)
  stuff_margin_unit: quantile  # what stuff_margin is: cosine (a cosine lead) or quantile (that quantile of the leads of the raw stuff pixels of the view, or points, labelled together: relative to the teacher's similarity scale)
  stuff_margin: 0.25  # a pixel of a raw stuff class whose most similar class leads the runner-up class (synonyms of one class are one) by at least this margin (see the unit) keeps its class: a cluster reaching across a wall cannot take the wall pixels the field is sure of; null: none kept for it (published). Quantile 0.25 chosen on the dev rooms with the realistic teacher (PQ^scene 62.4 against 62.2 with the cosine 0.1 chosen for the clean stand-in; benchmarks/RESULTS.md)
panoptic_classes: denoised  # the classes fused with the instances for PQ: raw (one instance of several raw classes splits into several segments) or denoised
min_class_fraction: 0.005  # the Panoptic Lifting filter, for pq_scene_filtered
protocol: benchmark  # rules of mIoU, mAcc, mCov, mWCov: benchmark (one confusion matrix per scene; best IoU per (class, id)) or pvlff (the paper's evaluator: per-view means, the largest intersection, an id with its majority class; src/pvlff/inference/paper_protocol.py); PQ^scene always follows the benchmark
points: true  # also query the field at the scene's labelled points (3D metrics, PLY export)
panels: true  # a PNG panel per view and the hierarchy figure
