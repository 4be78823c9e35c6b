# The documentation site: `mkdocs build --strict` (a broken link, nav entry, anchor or
# docstring reference is an error), `mkdocs serve` to read it locally. The API pages are
# made from the docstrings by mkdocstrings, read statically (griffe): nothing is imported.
site_name: cmdea
site_description: Drive-by estimation of CA mortar disengagement under slab track
site_dir: site
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            heading_level: 3

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - User guide:
      - Install: install.md
      - The paper study: paper-study.md
      - Configuration: configuration.md
      - Rerunning a scenario: rerunning.md
      - Your own measurement: own-measurement.md
      - Field measurements and the field study: field.md
      - A line in segments: line.md
      - On a cluster: cluster.md
      - The pinned environment: environment.md
      - CI and the regression check: ci.md
  - Model and estimators:
      - The model: model.md
      - The estimators: estimators.md
      - Robust estimation: robust-estimation.md
      - Where the damage information lives: profile-information.md
  - File formats: file-formats.md
  - API reference:
      - api/index.md
      - The coupled model: api/model.md
      - Track, damage, noise and measurement: api/inputs.md
      - A campaign's files: api/campaign.md
      - Estimation: api/estimation.md
      - Metrics: api/metrics.md
      - A line in segments: api/line.md
      - Files, configuration, errors and pipelines: api/io.md
  - Performance: performance.md
  - Results: results.md
  - History: history.md
