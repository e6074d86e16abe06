# API reference, built from the docstrings: `make docs` (mkdocs build --strict).
site_name: handmodel
site_description: Contact forces on under-actuated robot hands from posture and motor effort.
docs_dir: docs
site_dir: build/docs
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - API reference:
      - handmodel: api/handmodel.md
      - description: api/description.md
      - model: api/model.md
      - terms: api/terms.md
      - estimation: api/estimation.md
      - modelfile: api/modelfile.md
      - designs: api/designs.md
      - sensing: api/sensing.md
      - sim: api/sim.md
      - paper: api/paper.md
      - viz: api/viz.md
      - cli: api/cli.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              # types are in the signatures; docstrings give units, frames and signs
              warn_missing_types: false
            show_submodules: true
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 1
            separate_signature: true
            show_signature_annotations: true
