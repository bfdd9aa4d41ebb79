site_name: tsfault
site_description: Actuator fault estimation for nonlinear systems with Takagi–Sugeno fuzzy models
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true
  # CHANGELOG.md at the repository root, included by docs/changelog.md
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
# MathJax is served from the site (docs/_ext/mathjax_files.py), so the maths renders offline
extra_css:
  - stylesheets/extra.css
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-svg-full.js
hooks:
  - docs/_ext/mathjax_files.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            # the docstrings' Sphinx roles (:func:`...`) as links (docs/_ext/sphinx_roles.py)
            extensions: [docs/_ext/sphinx_roles.py:SphinxRoles]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - The paper in one command: tutorials/paper.md
      - Your own plant: tutorials/own-plant.md
      - Disturbances, integral action, p > m: tutorials/plant-extensions.md
      - Your own data: tutorials/own-data.md
      - The Python API: tutorials/python-api.md
      - Choosing an estimator: tutorials/choosing-an-estimator.md
      - Monte Carlo studies: tutorials/monte-carlo.md
      - Studies on a cluster: tutorials/cluster.md
      - Adding an estimator: tutorials/adding-an-estimator.md
  - Estimators beyond the paper:
      - Overview: methods/README.md
      - PI observer: methods/pi.md
      - FAFE: methods/fafe.md
      - SMO-EOI: methods/smo-eoi.md
      - UIO: methods/uio.md
      - EKF: methods/ekf.md
      - Derivative estimators: methods/derivatives.md
  - Fault detection: detection.md
  - Fault-tolerant control: ftc.md
  - Deploying an estimator: deploying.md
  - "Real plant: the wind-turbine benchmark": wind-turbine.md
  - Reading the paper: paper-notes.md
  - Configuration reference: configuration.md
  - Architecture: architecture.md
  - API reference: api.md
  - Changelog: changelog.md
