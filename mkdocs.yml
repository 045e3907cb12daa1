site_name: needlebench
site_description: A benchmark for learning visuomotor policies for robotic surgical needle picking
# Where the site is served (canonical links, the sitemap): set NEEDLEBENCH_SITE_URL when deploying.
site_url: !ENV [NEEDLEBENCH_SITE_URL, "http://127.0.0.1:8000/"]
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  gen_pages.py
  render_images.py
  griffe_rst.py
  sitegen/
  __pycache__/
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_pages.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_rst.py:RstRoles
            show_source: false
            show_submodules: false
            show_root_heading: true
            docstring_style: sphinx
            members_order: source
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn
