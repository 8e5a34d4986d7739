"""MkDocs hooks: the generated case-file reference, and the index page's list of every page.

Both run at build time, so neither can drift: the reference is walked from the pydantic model,
and a page added to docs/ appears in the index's list (and in the navigation) without an edit.
"""

import re

from mkdocs.structure.files import File

from chutecli.case_reference import case_reference_markdown

#: Where the index page wants the list of every page.
PAGES_MARKER = "<!-- every page -->"


def on_files(files, config):
    files.append(File.generated(config, "case-file-reference.md", content=case_reference_markdown()))
    return files


def _title(file) -> str:
    found = re.search(r"^# (.+)$", file.content_string, re.M)
    return found.group(1).strip() if found else file.src_uri


def on_page_markdown(markdown, page, config, files):
    if PAGES_MARKER not in markdown:
        return markdown
    pages = sorted((f for f in files.documentation_pages() if f.src_uri != page.file.src_uri), key=lambda f: f.src_uri)
    listing = "\n".join(f"- [{_title(f)}]({f.src_uri})" for f in pages)
    return markdown.replace(PAGES_MARKER, listing)
