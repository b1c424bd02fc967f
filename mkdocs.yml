site_name: trajtrack
site_description: Safe trajectory tracking for a differential-drive robot with CEC, GPI and a hybrid of the two
docs_dir: docs
site_dir: site
strict: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenarios: scenarios.md
  - Controllers:
      - Choosing and adding one: controllers/index.md
      - Simple (baseline): controllers/simple.md
      - CEC: controllers/cec.md
      - GPI: controllers/gpi.md
      - Hybrid: controllers/hybrid.md
  - Plants: plants.md
  - Metrics: metrics.md
  - Experiments and tuning: experiments.md
  - Ray: ray.md
  - Results: results.md
  - Problem statement: problem.md
  - Architecture: architecture.md
  - Reference:
      - Options: reference/options.md
      - "API: scenarios": api/scenario.md
      - "API: controllers": api/controllers.md
      - "API: plants": api/plants.md
      - "API: running and studies": api/running.md

# docs/ also holds the scripts that draw the figures and write the generated pages
exclude_docs: |
  *.py
# the results files, added as pages by docs/hooks.py and linked from results.md
not_in_nav: |
  /benchmarks/results/

hooks:
  - docs/hooks.py

validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            show_if_no_docstring: false
            docstring_section_style: list

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
