site_name: pendubot_gym
site_description: Gymnasium environments for underactuated robots, the papers' controllers as reference policies, and RL baselines
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            # The docstrings give types in the signatures, not in the Args sections.
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true

# Broken links and anchors between the pages fail the strict build.
validation:
  links:
    not_found: warn
    anchors: warn

nav:
  - Home: index.md
  - Environments: environments.md
  - Vector envs: vector.md
  - The model: model.md
  - Reference controllers: controllers.md
  - The Pendubot lab: lab.md
  - Throwing: throwing.md
  - Pivots and flips: cyclic.md
  - Learning and results: learning.md
  - Training: training.md
  - RealAIGym: realaigym.md
  - Lessons: lessons.md
  - Speed: speed.md
  - Reproduction: reproduction.md
  - Errata: ERRATA.md
  - Architecture: architecture.md
  - API reference: api.md
