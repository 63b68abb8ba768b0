"""The lessons and the report as a small static site, readable in any browser.

:func:`build_site` writes, under ``out_dir``: ``index.html`` (every lesson, appendix and
report page in order, each notebook under its first heading; a notebook that did not run
to the end is marked, one absent from ``executed_dir`` listed as not executed);
``notebooks/NAME.html`` (each executed notebook by nbconvert, figures inline, so a page is
one file); ``docs/NAME.md`` as ``docs/NAME.html`` (mistune, GitHub's heading anchors),
with the other files of ``docs_dir`` (figures) copied beside them. The two folders mirror
the repository's, and a link to ``foo.md`` or ``foo.ipynb`` becomes ``foo.html`` wherever
the site holds that page, so links between pages land as on GitHub.
"""

from __future__ import annotations

import html
import re
import shutil
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

#: The style of the report pages and the index (the notebooks keep nbconvert's).
CSS = """body { font-family: system-ui, sans-serif; line-height: 1.5; color: #1f2328; margin: 0; }
main { max-width: 60em; margin: 0 auto; padding: 1em 1.5em 3em; }
table { border-collapse: collapse; margin: 1em 0; display: block; overflow-x: auto; }
th, td { border: 1px solid #d0d7de; padding: 0.3em 0.6em; vertical-align: top; }
th, code, pre { background: #f6f8fa; }
code { padding: 0.1em 0.3em; border-radius: 4px; font-size: 90%; }
pre { padding: 0.8em; overflow-x: auto; border-radius: 6px; } pre code { padding: 0; }
img { max-width: 100%; }
.failed { color: #b42318; font-weight: 600; } .missing { color: #6e7781; }"""

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title><style>{css}</style>
{head}</head>
<body>
{nav}
<main>
{body}
</main>
</body></html>
"""

#: TeX on the report pages, typeset by MathJax from its CDN (offline it shows as written).
MATHJAX = '<script async src="https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-chtml.js"></script>\n'

_FAILED_BANNER = ('<div class="ifo-failed" style="background:#fef3f2;border:1px solid #b42318;'
                  'color:#b42318;padding:0.8em 1.2em;margin:1em;font-weight:600">'
                  'This notebook did not run to the end: {why}. The outputs below stop '
                  'there.</div>')

_HREF = re.compile(r"""(\shref=)(["'])(.*?)\2""", re.IGNORECASE)


def build_site(executed_dir, docs_dir, out_dir, lessons: Sequence[str] = (),
               appendices: Sequence[str] = ()) -> Path:
    """Write the site (see the module) under ``out_dir``; returns its ``index.html``.

    Args:
        executed_dir: folder of executed notebooks, e.g. the pipeline's ``OUT/notebooks``.
        docs_dir: the report's Markdown pages (may be absent).
        out_dir: the site's folder; pages there are overwritten, nothing is removed.
        lessons, appendices: notebook names in the index's order; executed notebooks in
            neither follow, by name.

    Raises:
        FileNotFoundError: ``executed_dir`` is not a folder.
    """
    executed_dir, docs_dir, out_dir = Path(executed_dir), Path(docs_dir), Path(out_dir)
    if not executed_dir.is_dir():
        raise FileNotFoundError(f"no executed notebooks: {str(executed_dir)!r} is not a "
                                "folder (python -m ifo_kit pipeline writes them)")
    out_dir.mkdir(parents=True, exist_ok=True)
    executed = {p.name: p for p in sorted(executed_dir.glob("*.ipynb"))}
    named = list(dict.fromkeys([*lessons, *appendices]))
    docs = _doc_pages(docs_dir)
    # every page the site will hold, so links are rewritten only to pages that exist
    pages = {(out_dir / "notebooks" / name).with_suffix(".html").resolve() for name in executed}
    pages |= {(out_dir / "docs" / rel).with_suffix(".html").resolve() for rel in docs}
    entries = {name: _write_notebook_page(path, out_dir, pages) for name, path in executed.items()}
    doc_titles = {rel: _write_doc_page(docs_dir, rel, out_dir, pages) for rel in docs}
    if docs_dir.is_dir():
        for path in sorted(docs_dir.rglob("*")):   # figures beside the pages
            dest = out_dir / "docs" / path.relative_to(docs_dir)
            if path.is_file() and path.suffix != ".md" and dest.resolve() != path.resolve():
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(path, dest)

    def item(href, title, mark=""):
        return f'<li><a href="{html.escape(href)}">{html.escape(title)}</a>{mark}</li>'

    body = ["<h1>ifo-kit: the lessons and the report</h1>"]
    for heading, names in (("Lessons", list(lessons)), ("Appendices", list(appendices)),
                           ("Other notebooks" if named else "Notebooks",
                            [n for n in executed if n not in named])):
        if names:
            body.append(f"<h2>{heading}</h2>\n<ol>")
        for name in names:
            if name not in entries:
                body.append(f'<li><span class="missing">{html.escape(name)} '
                            "(not executed)</span></li>")
                continue
            title, why = entries[name]
            body.append(item("notebooks/" + Path(name).with_suffix(".html").name, title,
                             f' <span class="failed">(did not run to the end: '
                             f'{html.escape(why)})</span>' if why else ""))
        if names:
            body.append("</ol>")
    if docs:
        body += ["<h2>The report</h2>\n<ol>", *(item("docs/" + Path(rel).with_suffix(".html")
                                                      .as_posix(), title)
                                                 for rel, title in doc_titles.items()), "</ol>"]
    index = out_dir / "index.html"
    index.write_text(_PAGE.format(title="ifo-kit", css=CSS, head="", nav="",
                                  body="\n".join(body)), encoding="utf-8")
    return index


def notebook_title(notebook, default: str) -> str:
    """A notebook's first markdown heading as plain text, else ``default``."""
    for cell in notebook.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if re.match(r"#{1,6}\s", line.strip()):
                    return _plain(line.strip().strip("#").strip())
    return default


def notebook_failure(notebook) -> str | None:
    """Why an executed notebook did not run to the end (a cell's error, or a code cell
    that never ran), or ``None``."""
    code = [(k, c) for k, c in enumerate(notebook.cells, 1) if c.cell_type == "code"]
    of = len(notebook.cells)
    for number, cell in code:
        for output in cell.get("outputs", []):
            if output.get("output_type") == "error":
                return f"cell {number} of {of} raised {output.get('ename', 'an error')}"
    for number, cell in code:
        if cell.source.strip() and cell.get("execution_count") is None:
            return f"cell {number} of {of} never ran"
    return None


def _write_notebook_page(path: Path, out_dir: Path, pages: set[Path]) -> tuple[str, str | None]:
    """Convert one executed notebook; returns (its title, why it failed or None)."""
    import nbformat
    from nbconvert import HTMLExporter

    notebook = nbformat.read(path, as_version=4)
    title, why = notebook_title(notebook, path.stem), notebook_failure(notebook)
    text, _ = HTMLExporter(embed_images=True).from_notebook_node(
        notebook, resources={"metadata": {"name": title, "path": str(path.parent)}})
    header = _nav("../index.html") + (_FAILED_BANNER.format(why=html.escape(why)) if why else "")
    text = re.sub(r"(<body[^>]*>)", lambda m: m.group(1) + "\n" + header, text, count=1)
    _write(out_dir / "notebooks" / path.name, text, pages)
    return title, why


def _doc_pages(docs_dir: Path) -> list[str]:
    """The report's pages (posix paths under ``docs_dir``): ``index.md``, the pages it
    links in their order, then the rest by name."""
    if not docs_dir.is_dir():
        return []
    found = sorted(p.relative_to(docs_dir).as_posix() for p in docs_dir.rglob("*.md"))
    order = []
    if "index.md" in found:
        links = re.findall(r"\]\(([^)\s]+)", (docs_dir / "index.md").read_text(encoding="utf-8"))
        order = list(dict.fromkeys(["index.md", *(urlsplit(link).path for link in links
                                                  if urlsplit(link).path in found)]))
    return order + [rel for rel in found if rel not in order]


def _write_doc_page(docs_dir: Path, rel: str, out_dir: Path, pages: set[Path]) -> str:
    """Render one Markdown page of the report (tables, math, raw HTML, GitHub's heading
    anchors); returns its title."""
    import mistune
    from mistune.toc import add_toc_hook

    text = (docs_dir / rel).read_text(encoding="utf-8")
    title = next((_plain(m.group(1)) for m in re.finditer(r"^#\s+(.+?)\s*#*\s*$", text, re.M)),
                 Path(rel).stem)
    render = mistune.create_markdown(escape=False, plugins=["table", "strikethrough", "url",
                                                            "footnotes", "math"])
    seen: dict[str, int] = {}

    def github_anchor(token, index):   # a repeated heading gets -1, -2, ...
        slug = re.sub(r"[^\w\- ]", "", _plain(token["text"]).lower()).replace(" ", "-")
        seen[slug] = seen.get(slug, -1) + 1
        return slug if seen[slug] == 0 else f"{slug}-{seen[slug]}"

    add_toc_hook(render, min_level=1, max_level=6, heading_id=github_anchor)
    _write(out_dir / "docs" / rel, _PAGE.format(
        title=html.escape(title), css=CSS, head=MATHJAX, body=render(text),
        nav=_nav("../" * len(Path(rel).parts) + "index.html")), pages)
    return title


def _plain(text: str) -> str:
    """Markdown inline text as plain text: links as their text, no code or emphasis marks."""
    return re.sub(r"[`*]", "", re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)).strip()


def _nav(home: str) -> str:
    return (f'<nav style="font-family:system-ui,sans-serif;padding:0.6em 1.5em;'
            f'border-bottom:1px solid #d0d7de;background:#f6f8fa">'
            f'<a href="{html.escape(home)}">ifo-kit: the lessons and the report</a></nav>')


def _write(source: Path, text: str, pages: set[Path]) -> None:
    """Write the page of ``source`` (``.html``), each link to a ``.md`` or ``.ipynb`` the
    site holds as a page rewritten to that page."""
    target = source.with_suffix(".html")

    def swap(match):
        parts = urlsplit(html.unescape(match.group(3)))
        if parts.scheme or parts.netloc or not parts.path.endswith((".md", ".ipynb")):
            return match.group(0)
        new_path = Path(parts.path).with_suffix(".html").as_posix()
        if (target.parent / new_path).resolve() not in pages:
            return match.group(0)
        new = urlunsplit(("", "", new_path, parts.query, parts.fragment))
        return f"{match.group(1)}{match.group(2)}{html.escape(new)}{match.group(2)}"

    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(_HREF.sub(swap, text), encoding="utf-8")
