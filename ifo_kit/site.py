"""The lessons and the report as a small static site, readable in any browser.

:func:`build_site` writes, under ``out_dir``:

- ``index.html``: links to every lesson, then every appendix, then every report page, in
  order, each notebook under its title (its first markdown heading). A notebook that did
  not run to the end (a cell raised, or a cell never ran) is marked there, and on its page;
  a notebook named in the order but absent from ``executed_dir`` is listed as not executed,
  without a link.
- ``notebooks/NAME.html``: each executed notebook of ``executed_dir`` (``NAME.ipynb``),
  converted by nbconvert's HTML exporter with its outputs; figures are inline
  (``data:image/...;base64`` URIs), so a page is one self-contained file.
- ``docs/NAME.html``: each Markdown page ``docs_dir/NAME.md`` (subfolders kept), rendered
  with mistune (nbconvert's own Markdown renderer); every other file of ``docs_dir``
  (figures) is copied beside the pages, so relative image links keep working.

The two folders mirror the repository's ``notebooks/`` and ``docs/``, so relative links
between pages keep working: a link to ``foo.md`` or ``foo.ipynb`` is rewritten to
``foo.html`` wherever the site holds that page (a link to a file the site does not hold is
left as written). Headings of the report pages get GitHub's anchors (``#the-pages``), so
``page.md#section`` links land where they do on GitHub.

``python -m ifo_kit site`` builds it from a pipeline's output folder; ``python -m ifo_kit
pipeline`` builds it after executing the notebooks (a failing one included).
"""

from __future__ import annotations

import html
import re
import shutil
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

#: The site's style for the report pages and the index (the notebooks keep nbconvert's).
CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; line-height: 1.5;
       color: #1f2328; margin: 0; }
nav { padding: 0.6em 1.5em; border-bottom: 1px solid #d0d7de; background: #f6f8fa; }
main { max-width: 60em; margin: 0 auto; padding: 1em 1.5em 3em; }
table { border-collapse: collapse; margin: 1em 0; display: block; overflow-x: auto; }
th, td { border: 1px solid #d0d7de; padding: 0.3em 0.6em; vertical-align: top; }
th { background: #f6f8fa; }
code { background: #f6f8fa; padding: 0.1em 0.3em; border-radius: 4px; font-size: 90%; }
pre { background: #f6f8fa; padding: 0.8em; overflow-x: auto; border-radius: 6px; }
pre code { padding: 0; background: none; }
img { max-width: 100%; }
.failed { color: #b42318; font-weight: 600; }
.missing { color: #6e7781; }
"""

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{css}</style>
{head}</head>
<body>
{nav}
<main>
{body}
</main>
</body>
</html>
"""

#: TeX on the report pages (mistune's math plugin writes ``\(...\)`` and ``$$...$$``),
#: typeset by MathJax from its CDN; offline the TeX shows as written.
MATHJAX = ('<script async src="https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-chtml.js">'
           '</script>\n')

#: The banner on the page of a notebook that did not run to the end.
_FAILED_BANNER = ('<div class="ifo-failed" style="background:#fef3f2;border:1px solid #b42318;'
                  'color:#b42318;padding:0.8em 1.2em;margin:1em;font-weight:600">'
                  'This notebook did not run to the end: {why}. The outputs below stop '
                  'there.</div>')

_HREF = re.compile(r"""(\shref=)(["'])(.*?)\2""", re.IGNORECASE)
_PAGE_SUFFIXES = (".md", ".ipynb")


def build_site(executed_dir, docs_dir, out_dir, lessons: Sequence[str] = (),
               appendices: Sequence[str] = ()) -> Path:
    """Write the site (see the module's docstring) under ``out_dir``; returns the path of
    its ``index.html``.

    Args:
        executed_dir: folder of executed notebooks (``*.ipynb``, with outputs), e.g. the
            pipeline's ``<output>/notebooks``.
        docs_dir: the report's folder of Markdown pages (``docs/``); may be absent (no
            report pages then).
        out_dir: the site's folder, created if needed; pages already there are
            overwritten, nothing else is removed.
        lessons, appendices: notebook file names in the order the index lists them
            (the pipeline's ``LESSONS`` and ``APPENDICES``). Executed notebooks named in
            neither follow them, in name order.

    Raises:
        FileNotFoundError: ``executed_dir`` is not a folder.
    """
    executed_dir, out_dir = Path(executed_dir), Path(out_dir)
    docs_dir = Path(docs_dir)
    if not executed_dir.is_dir():
        raise FileNotFoundError(f"no executed notebooks: {str(executed_dir)!r} is not a "
                                "folder (python -m ifo_kit pipeline writes them)")
    out_dir.mkdir(parents=True, exist_ok=True)
    executed = {p.name: p for p in sorted(executed_dir.glob("*.ipynb"))}
    named = list(dict.fromkeys([*lessons, *appendices]))
    others = [name for name in executed if name not in named]
    groups = [("Lessons", list(lessons)), ("Appendices", list(appendices)),
              ("Other notebooks" if named else "Notebooks", others)]
    docs = _doc_pages(docs_dir)

    # every page the site will hold, so links are rewritten only to pages that exist
    pages = {(out_dir / "notebooks" / name).with_suffix(".html").resolve()
             for name in executed}
    pages |= {(out_dir / "docs" / rel).with_suffix(".html").resolve() for rel in docs}

    entries = {}
    for name, path in executed.items():
        entries[name] = _write_notebook_page(path, out_dir, pages)
    doc_titles = {}
    for rel in docs:
        doc_titles[rel] = _write_doc_page(docs_dir, rel, out_dir, pages)
    if docs_dir.is_dir():
        _copy_doc_files(docs_dir, out_dir / "docs")

    body = ["<h1>ifo-kit: the lessons and the report</h1>"]
    for heading, names in groups:
        if not names:
            continue
        body.append(f"<h2>{heading}</h2>\n<ol>")
        for name in names:
            if name not in entries:
                body.append(f'<li><span class="missing">{html.escape(name)} '
                            "(not executed)</span></li>")
                continue
            title, why = entries[name]
            href = "notebooks/" + Path(name).with_suffix(".html").name
            mark = (f' <span class="failed">(did not run to the end: {html.escape(why)})'
                    "</span>" if why else "")
            body.append(f'<li><a href="{html.escape(href)}">{html.escape(title)}</a>{mark}'
                        "</li>")
        body.append("</ol>")
    if docs:
        body.append("<h2>The report</h2>\n<ol>")
        for rel, title in doc_titles.items():
            href = "docs/" + Path(rel).with_suffix(".html").as_posix()
            body.append(f'<li><a href="{html.escape(href)}">{html.escape(title)}</a></li>')
        body.append("</ol>")
    index = out_dir / "index.html"
    index.write_text(_PAGE.format(title="ifo-kit", css=CSS, head="", nav="",
                                body="\n".join(body)),
                     encoding="utf-8")
    return index


# ------------------------------------------------------------------ notebooks

def notebook_title(notebook, default: str) -> str:
    """A notebook's first markdown heading (``# 03 · The video discriminator`` ->
    ``03 · The video discriminator``), else ``default``."""
    for cell in notebook.cells:
        if cell.cell_type != "markdown":
            continue
        for line in cell.source.splitlines():
            if re.match(r"#{1,6}\s", line.strip()):
                return _plain(line.strip().lstrip("#").strip().rstrip("#").strip())
    return default


def notebook_failure(notebook) -> str | None:
    """Why an executed notebook did not run to the end (a cell's error output, or a code
    cell that never ran), or ``None`` if every code cell ran without an error."""
    cells = notebook.cells
    for number, cell in enumerate(cells, 1):
        if cell.cell_type != "code":
            continue
        for output in cell.get("outputs", []):
            if output.get("output_type") == "error":
                return f"cell {number} of {len(cells)} raised {output.get('ename', 'an error')}"
    for number, cell in enumerate(cells, 1):
        if (cell.cell_type == "code" and cell.source.strip()
                and cell.get("execution_count") is None):
            return f"cell {number} of {len(cells)} never ran"
    return None


def _write_notebook_page(path: Path, out_dir: Path, pages: set[Path]) -> tuple[str, str | None]:
    """Convert one executed notebook; returns (its title, why it failed or None)."""
    import nbformat
    from nbconvert import HTMLExporter

    notebook = nbformat.read(path, as_version=4)
    title = notebook_title(notebook, path.stem)
    why = notebook_failure(notebook)
    exporter = HTMLExporter(embed_images=True)   # outputs' figures are inline anyway
    text, _ = exporter.from_notebook_node(
        notebook, resources={"metadata": {"name": title, "path": str(path.parent)}})
    target = (out_dir / "notebooks" / path.name).with_suffix(".html")
    header = _nav("../index.html") + (_FAILED_BANNER.format(why=html.escape(why)) if why else "")
    text = re.sub(r"(<body[^>]*>)", lambda m: m.group(1) + "\n" + header, text, count=1)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(_rewrite_links(text, target, pages), encoding="utf-8")
    return title, why


# ------------------------------------------------------------------ the report

def _doc_pages(docs_dir: Path) -> list[str]:
    """The report's pages (paths relative to ``docs_dir``, posix): ``index.md`` first,
    then the pages it links, in the order it links them, then the rest by name."""
    if not docs_dir.is_dir():
        return []
    found = sorted(p.relative_to(docs_dir).as_posix() for p in docs_dir.rglob("*.md"))
    order = []
    if "index.md" in found:
        order.append("index.md")
        text = (docs_dir / "index.md").read_text(encoding="utf-8")
        for link in re.findall(r"\]\(([^)\s]+)", text):
            rel = urlsplit(link).path
            if rel in found and rel not in order:
                order.append(rel)
    return order + [rel for rel in found if rel not in order]


def _write_doc_page(docs_dir: Path, rel: str, out_dir: Path, pages: set[Path]) -> str:
    """Render one Markdown page of the report; returns its title."""
    text = (docs_dir / rel).read_text(encoding="utf-8")
    title = next((_plain(m.group(1)) for m in re.finditer(r"^#\s+(.+?)\s*#*\s*$", text, re.M)),
                 Path(rel).stem)
    target = (out_dir / "docs" / rel).with_suffix(".html")
    depth = len(Path(rel).parts)    # docs/ and any subfolder, back to the site's root
    body = _markdown(text)
    page = _PAGE.format(title=html.escape(title), css=CSS, head=MATHJAX, body=body,
                        nav=_nav("../" * depth + "index.html"))
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(_rewrite_links(page, target, pages), encoding="utf-8")
    return title


def _markdown(text: str) -> str:
    """Markdown -> HTML with mistune: tables, ``$...$`` math, raw HTML passed through
    (the report's generated-table comments stay comments), GitHub's heading anchors."""
    import mistune
    from mistune.toc import add_toc_hook

    render = mistune.create_markdown(escape=False, plugins=["table", "strikethrough",
                                                            "url", "footnotes", "math"])
    seen: dict[str, int] = {}

    def heading_id(token, index):
        return _github_slug(token["text"], seen)

    add_toc_hook(render, min_level=1, max_level=6, heading_id=heading_id)
    return render(text)


def _github_slug(text: str, seen: dict[str, int]) -> str:
    """GitHub's anchor of a heading: its text, lower case, punctuation dropped, spaces as
    hyphens; a repeated heading gets ``-1``, ``-2``, ..."""
    slug = re.sub(r"[^\w\- ]", "", _plain(text).lower()).replace(" ", "-")
    count = seen.get(slug, 0)
    seen[slug] = count + 1
    return slug if count == 0 else f"{slug}-{count}"


def _copy_doc_files(docs_dir: Path, target: Path) -> None:
    """Copy every file of the report's folder but its Markdown pages (figures) beside the
    rendered pages."""
    for path in sorted(docs_dir.rglob("*")):
        if not path.is_file() or path.suffix == ".md":
            continue
        dest = target / path.relative_to(docs_dir)
        if dest.resolve() == path.resolve():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dest)


# ------------------------------------------------------------------ shared

def _plain(text: str) -> str:
    """Markdown inline text as plain text: links as their text, no code or emphasis marks."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[`*]", "", text).strip()


def _nav(home: str) -> str:
    return (f'<nav style="font-family:system-ui,sans-serif;padding:0.6em 1.5em;'
            f'border-bottom:1px solid #d0d7de;background:#f6f8fa">'
            f'<a href="{html.escape(home)}">ifo-kit: the lessons and the report</a></nav>')


def _rewrite_links(text: str, page: Path, pages: set[Path]) -> str:
    """``href="foo.md"`` / ``"foo.ipynb"`` -> ``"foo.html"`` where ``pages`` holds that
    page (resolved from ``page``'s folder); every other link is left as written."""
    folder = page.parent

    def swap(match):
        url = html.unescape(match.group(3))
        parts = urlsplit(url)
        if parts.scheme or parts.netloc or not parts.path.endswith(_PAGE_SUFFIXES):
            return match.group(0)
        new_path = str(Path(parts.path).with_suffix(".html").as_posix())
        if (folder / new_path).resolve() not in pages:
            return match.group(0)
        new = urlunsplit(("", "", new_path, parts.query, parts.fragment))
        return f"{match.group(1)}{match.group(2)}{html.escape(new)}{match.group(2)}"

    return _HREF.sub(swap, text)
