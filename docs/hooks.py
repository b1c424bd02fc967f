"""MkDocs hooks (mkdocs.yml ``hooks:``): the results files become pages of the site.

The pages link to ``benchmarks/results/*.md`` by their place in the repository
(``../benchmarks/results/safety.md`` from docs/results.md), so the links work where the
Markdown is read as it is. The build adds each results file as a page under
``benchmarks/results/`` and points those links at it; a results file's own links to
``docs/...`` (its figures) are pointed at the site's copy.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]
RESULTS = "benchmarks/results"
_LINK = re.compile(r"(\]\()([^)\s#]+)(#[^)\s]*)?(\))")


def on_files(files: Files, config) -> Files:
    for path in sorted((ROOT / RESULTS).glob("*.md")):
        files.append(File.generated(config, f"{RESULTS}/{path.name}", abs_src_path=str(path)))
    return files


def _repo_path(page_uri: str) -> str:
    """Where the page's Markdown lies in the repository."""
    return page_uri if page_uri.startswith(RESULTS + "/") else f"docs/{page_uri}"


def _site_target(repo_target: str) -> str | None:
    """The site path (docs_dir-relative) of a repository path, if the site has it."""
    if repo_target.startswith("docs/"):
        return repo_target[len("docs/"):]
    if repo_target.startswith(RESULTS + "/") and repo_target.endswith(".md"):
        return repo_target
    return None


def on_page_markdown(markdown: str, page, config, files) -> str:
    uri = page.file.src_uri
    here = posixpath.dirname(_repo_path(uri))

    def fix(m: re.Match) -> str:
        target = m.group(2)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("/"):
            return m.group(0)            # a URL or an absolute path
        repo_target = posixpath.normpath(posixpath.join(here, target))
        site = _site_target(repo_target)
        if site is None:
            return m.group(0)            # left for MkDocs to report
        new = posixpath.relpath(site, posixpath.dirname(uri) or ".")
        return f"{m.group(1)}{new}{m.group(3) or ''}{m.group(4)}"

    return _LINK.sub(fix, markdown)


_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):<code>(~?)([^<]+)</code>")


def on_page_content(html: str, page, config, files) -> str:
    """Docstrings cite code with Sphinx roles (:func:`name`): show the name alone, its last
    part where it starts with "~"."""
    return _ROLE.sub(lambda m: f"<code>{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}</code>", html)
