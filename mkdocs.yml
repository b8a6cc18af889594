site_name: cbpp-opt
site_description: Constrained coverage-based path planning - exact solvers, the paper's heuristics, gap reports
docs_dir: docs
strict: true
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - The contract: contract.md
  - Command line: cli.md
  - Methods: methods.md
  - Studies: studies.md
  - Maps and missions: maps.md
  - Decisions: decisions.md
  - Formulations:
      - formulations/index.md
      - The MILP: formulations/milp.md
      - The exact solver: formulations/exact.md
      - Lattice bounds: formulations/bounds.md
      - Any-angle bounds: formulations/anyangle_bound.md
      - Refinement NLP: formulations/nlp_refine.md
  - Measured figures: figures.md
  - Architecture: architecture.md
  - API reference: api.md
  - Changelog: changelog.md
markdown_extensions:
  - attr_list
  - md_in_html
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      # relative to the directory mkdocs runs in, the repository root (where mkdocs.yml is)
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - autorefs
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
