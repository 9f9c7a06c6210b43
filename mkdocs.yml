site_name: ppm_pin
site_description: >-
  Dynamics, validation and computed-torque control of the Cheung & Hung (2005)
  planar parallel manipulator on Pinocchio
docs_dir: docs
strict: true
exclude_docs: |
  hooks.py
  griffe_math.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  # MathJax typesets the equations of the docstrings in the browser (fetched from a CDN;
  # without it they show as TeX source).
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              # reST `.. math::` blocks and :math: roles of the docstrings -> arithmatex.
              - docs/griffe_math.py:MathBlocks
            docstring_style: google
            docstring_options:
              # Types come from the signatures; the docstrings give meaning and units.
              warn_missing_types: false
            docstring_section_style: list
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - User guide:
      - Architecture: architecture.md
      - The mechanism: mechanism.md
      - Reference model: reference-model.md
      - Closed chains: closures.md
      - Robot file formats: formats.md
      - Symbolic models: symbolic.md
      - Validating a model: validation.md
      - Bring your own model: byom.md
      - Your mechanism, end to end: pipeline.md
      - What the harness found: paper-findings.md
      - The experiment: experiment.md
      - Monte-Carlo: montecarlo.md
      - Viewer: viewer.md
      - Notebooks: notebooks.md
      - Benchmarks: benchmarks.md
      - Errors: errors.md
      - Identification: identification.md
      - Derivatives: derivatives.md
  - Results:
      - Benchmark baseline: benchmarks/baseline.md
      - Monte-Carlo result: benchmarks/montecarlo/montecarlo.md
  # Replaced by docs/hooks.py with one page per public module:
  - API reference: api/index.md
