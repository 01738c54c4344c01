site_name: singletrack
site_description: A complete single-track car model with powertrain for driving simulators
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default

nav:
  - Home: index.md
  - Reference:
      - Inputs and outputs: reference/inputs-outputs.md
      - Equations: reference/equations.md
      - Variants: reference/variants.md
      - The default car: reference/vehicle-data.md
      - Scenarios: reference/scenarios.md
      - Logs of measured drives: reference/logs.md
  - Guides:
      - Model choices: model.md
      - Tyres: tyres.md
      - Fitting a car to a log: fit.md
      - Driving it in a browser: drive.md
      - Tracks: tracks.md
      - Motion cueing: motion.md
      - Gymnasium environments: gym.md
      - Robustness: robustness.md
      - Performance: performance.md
      - Real-time protocol: protocol.md
      - FMU: fmu.md
      - ROS 2: ros2.md
  - Validation: validation.md
  - API: api.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
