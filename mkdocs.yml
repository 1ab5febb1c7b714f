site_name: gaitsearch
site_description: Optimal gaits of the 1D chemo-mechanical crawler (arXiv:2405.09302)
docs_dir: docs
strict: true
theme:
  name: material
  font: false            # system fonts: the site fetches nothing from outside
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
  palette:
    primary: blue grey
    accent: deep orange
hooks:
  - docs/hooks/mathjax.py
  - docs/hooks/data_files.py
  - docs/hooks/explorer.py
extra_css:
  - assets/extra.css
extra_javascript:
  - assets/mathjax-config.js
  - assets/mathjax/tex-svg.js
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.details
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Results:
      - The answer: results/index.md
      - The continuum optimum: results/continuum.md
      - Asymptotic limits: results/asymptotics.md
      - "Frequency: the quasi-static limit": results/frequency.md
      - The paper reproduced: results/ansatz.md
      - Richer Fourier bases and the search: results/bases.md
      - "Finite amplitude: the full model": results/full-model.md
      - "The full model's optimum": results/full-model-optimum.md
      - "Coupled actuation: one drive": results/coupling.md
      - "The explorer: every optimum on one page": results/explorer.md
  - Validation: validation.md
  - Performance:
      - performance.md
      - Tuned constants: tuning.md
  - How-to:
      - Evaluate a control: howto/evaluate.md
      - Optimise in a basis: howto/optimise.md
      - The continuum optimum: howto/continuum.md
      - The edge-resolving basis: howto/segment-basis.md
      - "Coupled actuation: one drive": howto/coupled.md
      - Search richer control spaces: howto/search.md
      - Sweeps and the spec format: howto/sweeps.md
      - The full model: howto/full-model.md
      - Mode tables (files of controls): howto/mode-tables.md
      - Physical units and wave measures: howto/units.md
      - Figures of your own gaits: howto/plots.md
      - Movies of the crawler: howto/movies.md
      - Reproduce the study: howto/reproduce.md
      - The memory budget: howto/memory.md
  - Gallery:
      - gallery/index.md
      - "The answer: the continuum optimum P2*(lambda)": gallery/01_plot_headline.md
      - "The travelling wave of slow turnover": gallery/02_plot_travelling_wave.md
      - "Travelling or standing: the crossover": gallery/03_plot_crossover.md
      - "Which field carries the gain": gallery/04_plot_mechanism.md
      - "The edge layer of fast turnover": gallery/05_plot_edge_layer.md
      - "The full model's density against the first-order theory": gallery/06_plot_full_model_density.md
      - "The weak-actuation limit: the mean velocity over eps^2 tends to P2": gallery/07_plot_eps_limit.md
      - "Random search against the certified optimum": gallery/08_plot_random_search.md
      - "Movie: the travelling wave crawls": gallery/09_movie_travelling_wave.md
      - "Movie: the optimum of fast turnover crawls": gallery/10_movie_crawler.md
      - "Movie: the optimal gait from lambda = 0 to 1e12": gallery/11_movie_lambda.md
  - The physics: physics.md
  - Notes on the paper: paper-notes.md
  - The paper's equations: paper_equations.md
  - API reference:
      - Controls: reference/controls.md
      - Weak-actuation solvers: reference/weak.md
      - Optimisation: reference/optimization.md
      - Continuum optimum: reference/continuum.md
      - Search: reference/search.md
      - Segment basis: reference/segment.md
      - Sweeps: reference/sweep.md
      - Full model: reference/full_model.md
      - Utilities: reference/utilities.md
  - Contributing: contributing.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            show_if_no_docstring: false
exclude_docs: |
  *.py
  *.csv
  sources/
  hooks/
