"""The static site (``ifo_kit.site``): built from small notebooks written here with nbformat
(a matplotlib figure as their output; nothing is executed) and a two-page report, every
page the index links exists, every image of every page decodes, and the links between the
report's pages land (anchors included). One test, marked ``notebook``, builds it from the
pipeline's executed notebooks in ``output/notebooks/`` when there are any."""

from __future__ import annotations

import base64
import io
import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import nbformat
import pytest
from matplotlib.figure import Figure
from PIL import Image

from ifo_kit.cli import main
from ifo_kit.pipeline import APPENDICES, LESSONS, NOTEBOOK_DIR
from ifo_kit.site import build_site

REPO = NOTEBOOK_DIR.parent


class _Page(HTMLParser):
    """A page's links, image sources, element ids and list items (as text)."""

    def __init__(self, path: Path):
        super().__init__()
        self.path, self.hrefs, self.images, self.ids, self.items = path, [], [], set(), []
        self._item = None
        self.feed(path.read_text(encoding="utf-8"))

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "a" and attrs.get("href"):
            self.hrefs.append(attrs["href"])
            if self._item is not None:
                self._item["href"] = attrs["href"]
        if tag == "img":
            self.images.append(attrs.get("src") or "")
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        if attrs.get("name"):
            self.ids.add(attrs["name"])
        if tag == "li":
            self._item = {"text": "", "href": None}

    def handle_data(self, data):
        if self._item is not None:
            self._item["text"] += data

    def handle_endtag(self, tag):
        if tag == "li" and self._item is not None:
            self.items.append(self._item)
            self._item = None


def _pages(site: Path) -> dict[Path, _Page]:
    return {path.resolve(): _Page(path) for path in sorted(site.rglob("*.html"))}


def _local(href: str) -> bool:
    parts = urlsplit(href)
    return not (parts.scheme or parts.netloc)


def _target(page: Path, href: str) -> tuple[Path, str]:
    """The file a link names, and its fragment as written."""
    parts = urlsplit(href)
    path = (page.parent / unquote(parts.path)).resolve() if parts.path else page.resolve()
    return path, parts.fragment


def _lands(fragment: str, ids: set[str]) -> bool:
    """A browser's search for a fragment: the id as written, else percent-decoded."""
    return fragment in ids or unquote(fragment) in ids


def _check_images(pages: dict[Path, _Page]) -> int:
    """Every <img> of every page decodes (a data URI's base64 bytes, or the file its src
    names) to an image PIL opens; returns how many there were."""
    count = 0
    for path, page in pages.items():
        for src in page.images:
            count += 1
            match = re.fullmatch(r"data:image/(png|jpeg);base64,(.*)", src, re.S)
            if match:
                data = io.BytesIO(base64.b64decode(match.group(2), validate=True))
            else:
                assert _local(src) and not src.startswith("data:"), (path.name, src[:80])
                file = _target(path, src)[0]
                assert file.is_file(), f"{path.name}: <img src={src!r}> names no file"
                data = file
            with Image.open(data) as image:
                image.load()
                assert image.format in ("PNG", "JPEG"), (path.name, image.format)
                assert min(image.size) > 1, (path.name, image.size)
    return count


def _check_index_links(site: Path, pages: dict[Path, _Page]) -> list[dict]:
    """Every page the index links exists; returns the index's list items."""
    index = pages[(site / "index.html").resolve()]
    assert index.hrefs, "the index links nothing"
    for href in index.hrefs:
        assert _local(href), href
        assert _target(site / "index.html", href)[0].is_file(), f"index links missing {href}"
    return index.items


# ------------------------------------------------------------------ the small site

def _png_output() -> nbformat.NotebookNode:
    figure = Figure(figsize=(3, 2))
    figure.add_subplot().plot([0, 1, 2], [2, 0, 1])
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=50)
    return nbformat.v4.new_output("display_data", data={
        "image/png": base64.b64encode(buffer.getvalue()).decode("ascii"),
        "text/plain": "<Figure size 300x200 with 1 Axes>"})


def _notebook(path: Path, title: str, links: str = "", failed: bool = False) -> None:
    cells = [nbformat.v4.new_markdown_cell(f"# {title}\n\nSome background. {links}"),
             nbformat.v4.new_code_cell("plot()", execution_count=1, outputs=[_png_output()])]
    if failed:
        cells.append(nbformat.v4.new_code_cell("1 / 0", execution_count=2, outputs=[
            nbformat.v4.new_output("error", ename="ZeroDivisionError",
                                   evalue="division by zero", traceback=[])]))
        cells.append(nbformat.v4.new_code_cell("print('never ran')"))
    nbformat.write(nbformat.v4.new_notebook(cells=cells), path)


@pytest.fixture(scope="module")
def small_site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    executed, docs = root / "notebooks", root / "docs"
    executed.mkdir()
    (docs / "figures").mkdir(parents=True)
    _notebook(executed / "01_first.ipynb", "01 · The first lesson",
              "Next: [the second](02_second.ipynb); the report: [a page](../docs/other.md).")
    _notebook(executed / "02_second.ipynb", "02 · The second lesson", failed=True)
    _notebook(executed / "07_appendix.ipynb", "07 · Appendix: a study",
              "Back to [the first lesson](01_first.ipynb).")
    figure = Figure(figsize=(2, 2))
    figure.add_subplot().bar([0, 1], [1, 2])
    figure.savefig(docs / "figures" / "bars.png", dpi=40)
    (docs / "index.md").write_text(
        "# The report\n\n| page | what |\n|---|---|\n"
        "| [The other page](other.md) | a study |\n\n"
        "See [its section](other.md#a-section-with-ds-loss-10-demos) and the "
        "[first lesson](../notebooks/01_first.ipynb).\n", encoding="utf-8")
    (docs / "other.md").write_text(
        "# The other page\n\n## A section with `D`'s loss (10 demos)\n\n"
        "The loss $-\\log D(x_t)$ per step.\n\n![bars](figures/bars.png)\n\n"
        "Back to [the report](index.md#the-report).\n", encoding="utf-8")
    lessons = ("01_first.ipynb", "02_second.ipynb", "03_not_run.ipynb")
    index = build_site(executed, docs, root / "site", lessons=lessons,
                       appendices=("07_appendix.ipynb",))
    return index.parent


def test_build_site_returns_the_index_and_writes_every_page(small_site):
    assert (small_site / "index.html").is_file()
    written = sorted(p.relative_to(small_site).as_posix() for p in small_site.rglob("*.html"))
    assert written == ["docs/index.html", "docs/other.html", "index.html",
                       "notebooks/01_first.html", "notebooks/02_second.html",
                       "notebooks/07_appendix.html"]
    assert (small_site / "docs" / "figures" / "bars.png").is_file()


def test_the_index_links_every_page_in_order_under_its_title(small_site):
    items = _check_index_links(small_site, _pages(small_site))
    assert [item["href"] for item in items] == [
        "notebooks/01_first.html", "notebooks/02_second.html", None,
        "notebooks/07_appendix.html", "docs/index.html", "docs/other.html"]
    texts = [" ".join(item["text"].split()) for item in items]
    assert texts[0] == "01 · The first lesson"
    assert texts[1].startswith("02 · The second lesson") and "did not run to the end" in texts[1]
    assert "ZeroDivisionError" in texts[1]
    assert "03_not_run.ipynb" in texts[2] and "not executed" in texts[2]
    assert texts[3] == "07 · Appendix: a study"
    assert texts[4:] == ["The report", "The other page"]


def test_a_failed_notebook_gets_its_partial_page_marked(small_site):
    text = (small_site / "notebooks" / "02_second.html").read_text(encoding="utf-8")
    assert "did not run to the end" in text and "ZeroDivisionError" in text
    assert "data:image/png;base64," in text        # what ran before the error is there
    for complete in ("01_first.html", "07_appendix.html"):
        assert "did not run to the end" not in (small_site / "notebooks" / complete).read_text(
            encoding="utf-8")


def test_every_image_of_every_page_decodes(small_site):
    pages = _pages(small_site)
    assert _check_images(pages) == 4   # one figure per notebook, one on the report page
    assert all(src.startswith("data:image/png;base64,")
               for path, page in pages.items() if path.parent.name == "notebooks"
               for src in page.images)
    assert pages[(small_site / "docs" / "other.html").resolve()].images == ["figures/bars.png"]


def test_links_between_pages_resolve_anchors_included(small_site):
    pages = _pages(small_site)
    checked = 0
    for path, page in pages.items():
        for href in page.hrefs:
            if not _local(href):
                continue
            target, fragment = _target(path, href)
            assert not target.suffix == ".md", f"{path.name}: {href} not rewritten"
            assert target.is_file(), f"{path.name} links {href}, which does not exist"
            if fragment:
                assert _lands(fragment, pages[target].ids), f"{path.name}: {href} lands nowhere"
            checked += 1
    report = pages[(small_site / "docs" / "index.html").resolve()].hrefs
    assert {"other.html", "other.html#a-section-with-ds-loss-10-demos",
            "../notebooks/01_first.html"} <= set(report)
    lesson = pages[(small_site / "notebooks" / "01_first.html").resolve()].hrefs
    assert {"02_second.html", "../docs/other.html"} <= set(lesson)
    assert checked >= 10


def test_the_site_command_builds_from_an_output_folder(small_site, tmp_path, capsys):
    (tmp_path / "notebooks").mkdir()
    source = small_site.parent / "notebooks" / "01_first.ipynb"
    (tmp_path / "notebooks" / "01_first.ipynb").write_bytes(source.read_bytes())
    assert main(["site", "--output", str(tmp_path)]) == 0
    assert "site written to" in capsys.readouterr().out
    pages = _pages(tmp_path / "site")
    items = _check_index_links(tmp_path / "site", pages)
    assert len(items) == len(LESSONS) + len(APPENDICES) + 1 + len(list(
        (REPO / "docs").glob("*.md")))   # the kit's order, an extra notebook, the report
    assert _check_images(pages) >= 1
    assert main(["site", "--output", str(tmp_path / "absent")]) == 2   # one-line error


# ------------------------------------------------------------------ the real notebooks

@pytest.mark.notebook
def test_the_site_of_the_pipelines_executed_notebooks(tmp_path):
    executed = REPO / "output" / "notebooks"
    if not any(executed.glob("*.ipynb")):
        pytest.skip("no executed notebook in output/notebooks/ (python -m ifo_kit pipeline)")
    site = build_site(executed, REPO / "docs", tmp_path / "site", LESSONS, APPENDICES).parent
    pages = _pages(site)
    _check_index_links(site, pages)
    assert _check_images(pages) >= 1
    for path in executed.glob("*.ipynb"):
        assert (site / "notebooks" / path.with_suffix(".html").name).is_file()
