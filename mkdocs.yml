site_name: pvlff
site_description: Open-vocabulary 3D panoptic maps from posed RGB-D images
docs_dir: docs
site_dir: outputs/site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Getting started: index.md
  - Built-in scenes and teachers: scenes-and-teachers.md
  - Your own data: your-data.md
  - Real sensors and cameras: sensors.md
  - Training: training.md
  - Ablations, clusters, the scene suite: ablations.md
  - Evaluation and metric protocols: evaluation.md
  - Querying and the viewer: querying.md
  - Real teachers: real-teachers.md
  - Architecture: architecture.md
  - Results: RESULTS.md
  - The record of measurements: HISTORY.md
  - Python API: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src, .]
          options:
            show_source: false
            heading_level: 3
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
validation:
  links:
    not_found: warn
    anchors: warn
