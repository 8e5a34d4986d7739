"""MkDocs hook: adds the generated case-file reference to the site at build time."""

from mkdocs.structure.files import File

from chutecli.case_reference import case_reference_markdown


def on_files(files, config):
    files.append(File.generated(config, "case-file-reference.md", content=case_reference_markdown()))
    return files
