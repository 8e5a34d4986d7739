# The documentation site: `mkdocs build --strict` (the tests build it and check every
# internal link and anchor).  Every page in docs/ is in the site: with no `nav:` here,
# MkDocs lists them all, index first, then by file name; a new page needs no entry.
site_name: chute
site_description: Design tool for hood-and-spoon belt-conveyor transfers
docs_dir: docs
theme:
  name: mkdocs
  navigation_depth: 3
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/reference.py
markdown_extensions:
  - toc:
      permalink: true
  - attr_list
  - tables
  - fenced_code
  - mkdocs-click
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
