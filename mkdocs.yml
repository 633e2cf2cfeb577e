site_name: rmms
site_description: Automatic DH generation, forward and inverse kinematics for reconfigurable modular manipulators (Kelmar & Khosla)
docs_dir: docs
site_dir: site
strict: true
hooks:
  - docs/api/hooks.py
# the hook and the griffe extension are build code, not pages of the site
exclude_docs: |
  api/hooks.py
  api/griffe_sphinx.py
theme:
  name: mkdocs
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - docs/api/griffe_sphinx.py:SphinxHabits:
                  own_page: [rmms_cli.ik.analytic]
            show_submodules: true
            show_source: false
            show_root_heading: false
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            filters: public
nav:
  - Guides:
      - Method: method.md
      - Analytic IK: analytic-ik.md
      - The IK kernel: ik-kernel.md
      - URDF: urdf.md
      - HEBI: hebi.md
      - The module catalog: catalog.md
      - CoBRA module files: cobra.md
      - Batch runs: batch.md
      - Tracking: tracking.md
      - Dynamics: dynamics.md
      - Collision: collision.md
      - Search: search.md
      - Experiments: experiments.md
      - Benchmarks: benchmarks.md
      - Security: security.md
  - API reference:
      - api/index.md
      - rmms_cli: api/rmms_cli.md
      - spatial: api/spatial.md
      - modular: api/modular.md
      - dh: api/dh.md
      - kinematics: api/kinematics.md
      - dynamics: api/dynamics.md
      - collision: api/collision.md
      - ik: api/ik.md
      - ik.analytic: api/ik-analytic.md
      - formats: api/formats.md
      - arm: api/arm.md
      - batch: api/batch.md
      - plotting: api/plotting.md
      - experiments: api/experiments.md
      - design: api/design.md
      - process: api/process.md
