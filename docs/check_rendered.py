"""Check the built HTML documentation as a reader sees it, in headless Chromium.

Run after ``bash docs/build.sh``::

    python docs/check_rendered.py            # key pages + every page with math
    python docs/check_rendered.py theory.html thesis.html   # just these

Two kinds of check, each failure naming the page and the element:

* **static**, on every page under ``docs/_build/html`` (no browser): every ``<img>``
  (``src`` and ``srcset``) and every local script or stylesheet exists on disk; MathJax is
  loaded from the site, not a CDN; no Sphinx error block (``system-message``,
  ``problematic``); no ``Traceback`` / ``ERROR`` / ``...Error:`` in a gallery output block;
  no double backslash in inline math and no ``\\\\`` right before a letter in display math
  (an escaped backslash in a docstring or a reST file typesets as a line break).
* **in the browser**, on the key pages (index, theory, user guide, thesis, two gallery
  examples, the API page of ``identify``) and on every other page that has math: Chromium
  loads the page from disk (``--virtual-time-budget`` lets MathJax finish), dumps the DOM
  and takes a screenshot. Fails if raw ``\\(`` / ``\\[`` math is left in the text, if a
  math element has no ``mjx-container`` (MathJax did not typeset it), if MathJax reported
  a TeX error (``mjx-merror``), or if an image of the rendered DOM is missing.

Screenshots (the top ``--height`` pixels of each page, PNG) go to
``docs/_build/screenshots/<page path with / as __>.png``.

Exit status: 0 all good, 1 some check failed, 2 cannot check (no build, no Chromium).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

DOCS = Path(__file__).resolve().parent
HTML_DIR = DOCS / "_build" / "html"
SHOT_DIR = DOCS / "_build" / "screenshots"

# The pages a reader meets first; each must exist. A glob is resolved under the build.
KEY_PAGES = [
    "index.html",
    "theory.html",
    "user_guide.html",
    "thesis.html",
    "real_data.html",
    "developer.html",
    "auto_examples/plot_plid_vs_robust.html",
    "auto_examples/plot_fading_memory.html",
    "**/robustid.identify.html",
]

# Pages shot whole (their full height), not only the top --height pixels.
FULL_PAGES = {"real_data.html", "user_guide.html"}
FULL_PAGE_MAX_HEIGHT = 20000

# Run in the page after load (and again every 500 ms until Chromium dumps the DOM, so the
# last measurement is after MathJax typeset): widths that do not fit, as JSON in #PROBE_ID.
PROBE_ID = "check-rendered-probe"
PROBE = """<script>
(function () {
  function name(el) {
    var s = el.tagName.toLowerCase();
    if (el.classList.length) s += "." + Array.prototype.slice.call(el.classList, 0, 2).join(".");
    var a = el.closest("[id]");
    var txt = (el.innerText || "").replace(/\\s+/g, " ").slice(0, 60);
    return {el: s, where: a ? a.id : "", text: txt};
  }
  function measure() {
    var out = {width: window.innerWidth, page: document.documentElement.scrollWidth,
               height: document.documentElement.scrollHeight, items: []};
    document.querySelectorAll("table, pre").forEach(function (el) {
      if (!el.offsetParent || el.closest(".bd-sidebar-primary, .bd-sidebar-secondary")) return;
      var box = el.parentElement, item = name(el);
      if (el.tagName === "PRE") {
        if (el.scrollWidth > el.clientWidth + 1) {
          item.kind = "code block scrolls sideways";
          item.need = el.scrollWidth; item.have = el.clientWidth; out.items.push(item);
        }
      } else if (el.getBoundingClientRect().width > box.clientWidth + 1) {
        item.kind = "table wider than its box";
        item.need = Math.round(el.getBoundingClientRect().width);
        item.have = box.clientWidth; out.items.push(item);
      }
    });
    var node = document.getElementById("PROBE_ID");
    if (!node) {
      node = document.createElement("script");
      node.type = "application/json"; node.id = "PROBE_ID";
      document.body.appendChild(node);
    }
    node.textContent = JSON.stringify(out);
  }
  window.addEventListener("load", function () { measure(); setInterval(measure, 500); });
})();
</script>""".replace("PROBE_ID", PROBE_ID)

CHROMIUM_NAMES = ["chromium", "chromium-browser", "google-chrome", "google-chrome-stable"]
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--hide-scrollbars",
    "--mute-audio",
]

# MathJax 3 does not look for math inside these (its default skipHtmlTags), and the
# assistive MathML it adds is not TeX.
SKIP_TAGS = {
    "script", "noscript", "style", "textarea", "pre", "code",
    "annotation", "annotation-xml", "mjx-assistive-mml", "math",
}  # fmt: skip
VOID_TAGS = {
    "area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta",
    "param", "source", "track", "wbr",
}  # fmt: skip
RAW_MATH = re.compile(r"\\\(|\\\[")
OUTPUT_ERROR = re.compile(r"Traceback \(most recent call last\)|\bERROR\b|\b\w+Error:")


# --- a small DOM -----------------------------------------------------------------------


@dataclass
class Element:
    tag: str
    attrs: dict[str, str]
    parent: Element | None = None
    children: list[Element | str] = field(default_factory=list)
    line: int = 0

    @property
    def classes(self) -> list[str]:
        return self.attrs.get("class", "").split()

    def iter(self):
        yield self
        for child in self.children:
            if isinstance(child, Element):
                yield from child.iter()

    def text(self, skip: set[str] = frozenset()) -> str:
        parts = []
        for child in self.children:
            if isinstance(child, str):
                parts.append(child)
            elif child.tag not in skip:
                parts.append(child.text(skip))
        return "".join(parts)

    def ancestors(self):
        node = self.parent
        while node is not None:
            yield node
            node = node.parent

    def describe(self) -> str:
        """``tag.class#id`` of the element, and where it sits (nearest ancestor with an id)."""
        me = self.tag + "".join(f".{c}" for c in self.classes[:2])
        if "id" in self.attrs:
            me += f"#{self.attrs['id']}"
        where = next((a for a in self.ancestors() if "id" in a.attrs), None)
        line = f"line {self.line}" if self.line else ""
        inside = f"in #{where.attrs['id']}" if where is not None else ""
        extra = ", ".join(p for p in (line, inside) if p)
        return f"<{me}>" + (f" ({extra})" if extra else "")


class _TreeBuilder(HTMLParser):
    def __init__(self, lines: bool) -> None:
        super().__init__(convert_charrefs=True)
        self.root = Element("#document", {})
        self.stack = [self.root]
        self.lines = lines

    def _line(self) -> int:
        return self.getpos()[0] if self.lines else 0

    def handle_starttag(self, tag, attrs):
        el = Element(tag, {k: v or "" for k, v in attrs}, self.stack[-1], line=self._line())
        self.stack[-1].children.append(el)
        if tag not in VOID_TAGS:
            self.stack.append(el)

    def handle_startendtag(self, tag, attrs):
        el = Element(tag, {k: v or "" for k, v in attrs}, self.stack[-1], line=self._line())
        self.stack[-1].children.append(el)

    def handle_endtag(self, tag):
        for i in range(len(self.stack) - 1, 0, -1):  # tolerate unclosed elements
            if self.stack[i].tag == tag:
                del self.stack[i:]
                return

    def handle_data(self, data):
        self.stack[-1].children.append(data)


def parse(html: str, lines: bool = True) -> Element:
    """The element tree of ``html``; ``lines``: remember each element's source line."""
    builder = _TreeBuilder(lines)
    builder.feed(html)
    builder.close()
    return builder.root


def short(text: str, n: int = 90) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 1] + "…"


# --- the static checks -----------------------------------------------------------------


def local_target(page: Path, url: str) -> Path | None:
    """The file a relative URL of ``page`` points to; None for remote or data URLs."""
    parts = urlsplit(url)
    if parts.scheme in ("http", "https", "data", "mailto", "javascript") or parts.netloc:
        return None
    if parts.scheme == "file":
        return Path(unquote(parts.path))
    if not parts.path:
        return None
    return (page.parent / unquote(parts.path)).resolve()


def is_remote(url: str) -> bool:
    parts = urlsplit(url)
    return parts.scheme in ("http", "https") or url.startswith("//")


def image_problems(page: Path, dom: Element, known: frozenset[str] = frozenset()) -> list[str]:
    """Missing or remote images of ``dom``, leaving out the URLs in ``known``."""
    problems = []
    for el in dom.iter():
        if el.tag != "img":
            continue
        urls = [el.attrs.get("src", "")]
        urls += [c.strip().split()[0] for c in el.attrs.get("srcset", "").split(",") if c.strip()]
        for url in dict.fromkeys(urls):  # srcset often repeats src
            if url in known:
                continue
            if not url:
                problems.append(f"image without src: {el.describe()}")
            elif is_remote(url):
                problems.append(f"image from the network (not offline): {url} {el.describe()}")
            else:
                target = local_target(page, url)
                if target is not None and not target.is_file():
                    problems.append(f"missing image {url} -> {target}: {el.describe()}")
    return problems


def static_problems(page: Path, dom: Element) -> tuple[list[str], list[str]]:
    """(failures, warnings) of one page's source HTML."""
    problems = image_problems(page, dom)
    warnings = []
    for el in dom.iter():
        classes = el.classes
        if el.tag == "script" and el.attrs.get("src"):
            url = el.attrs["src"]
            if is_remote(url):
                if "mathjax" in url.lower():
                    problems.append(f"MathJax loaded from the network: {url}")
                else:
                    warnings.append(f"script from the network: {url}")
            else:
                target = local_target(page, url)
                if target is not None and not target.is_file():
                    problems.append(f"missing script {url} -> {target}: {el.describe()}")
        elif el.tag == "link" and "stylesheet" in el.attrs.get("rel", "") and el.attrs.get("href"):
            url = el.attrs["href"]
            if is_remote(url):
                warnings.append(f"stylesheet from the network: {url}")
            else:
                target = local_target(page, url)
                if target is not None and not target.is_file():
                    problems.append(f"missing stylesheet {url} -> {target}: {el.describe()}")
        if "system-message" in classes or "problematic" in classes:
            text = " ".join(c if isinstance(c, str) else c.text() for c in el.children)
            problems.append(f"Sphinx error block {el.describe()}: {short(text)}")
        if "sphx-glr-script-out" in classes:
            match = OUTPUT_ERROR.search(el.text())
            if match:
                problems.append(f"gallery output shows {match.group(0)!r}: {el.describe()}")
        if is_math(el):
            tex = el.text()
            if el.tag == "span" and "\\\\" in tex:
                problems.append(f"double backslash in inline math '{short(tex)}': {el.describe()}")
            elif el.tag == "div" and re.search(r"\\\\[A-Za-z]", tex):
                problems.append(
                    f"'\\\\' before a letter in display math '{short(tex)}': {el.describe()}"
                )
    return problems, warnings


def is_math(el: Element) -> bool:
    """A formula as Sphinx writes it: ``span.math`` (inline) or ``div.math`` (display)."""
    return el.tag in ("span", "div") and "math" in el.classes


def math_count(dom: Element) -> int:
    return sum(1 for el in dom.iter() if is_math(el))


# --- the browser checks ----------------------------------------------------------------


def find_chromium() -> str | None:
    explicit = os.environ.get("CHROMIUM")
    if explicit:
        return shutil.which(explicit)
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


def run_chromium(
    chromium: str, page: Path, shot: Path, *, budget_ms: int, timeout: float, size: str
) -> tuple[str, str]:
    """(DOM after the scripts ran, stderr) of ``page``; writes the screenshot to ``shot``."""
    with tempfile.TemporaryDirectory(prefix="check-rendered-") as profile:
        cmd = [
            chromium,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={size}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={shot}",
            "--dump-dom",
            page.as_uri(),
        ]
        proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,  # so a timeout ends Chromium's helpers too
        )
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise
        if proc.returncode != 0:
            raise RuntimeError(f"chromium exited {proc.returncode}: {chromium_errors(err)}")
        return out, err


def chromium_errors(stderr: str) -> str:
    """The lines of Chromium's stderr that say something (not its dbus / wrapper noise)."""
    noise = ("dbus", "unexpected operator", "bytes written to file", "Fontconfig")
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not any(n in ln for n in noise)]
    return short(" | ".join(lines[-5:]), 400) or "(nothing on stderr)"


def image_urls(dom: Element) -> frozenset[str]:
    urls = set()
    for el in dom.iter():
        if el.tag == "img":
            urls.add(el.attrs.get("src", ""))
            urls.update(
                c.strip().split()[0] for c in el.attrs.get("srcset", "").split(",") if c.strip()
            )
    return frozenset(urls)


def rendered_problems(
    page: Path, dom: Element, expected_math: int, static_images: frozenset[str] = frozenset()
) -> tuple[list[str], str]:
    """(failures, summary) of the DOM as Chromium left it; images of the source not again."""
    problems = []
    body = next((el for el in dom.iter() if el.tag == "body"), None)
    if body is None or not body.text().strip():
        return ["the browser produced an empty page"], ""
    # Raw TeX left in the text outside the math elements (MathJax looks there too).
    for el in dom.iter():
        if any(a.tag in SKIP_TAGS or is_math(a) for a in (el, *el.ancestors())):
            continue
        for child in el.children:
            if isinstance(child, str) and RAW_MATH.search(child):
                problems.append(f"raw TeX not typeset '{short(child.strip())}': {el.describe()}")
    typeset = 0
    for el in dom.iter():
        if is_math(el):
            if any(d.tag == "mjx-container" for d in el.iter()):
                typeset += 1
            else:
                tex = short(el.text())
                problems.append(f"formula not typeset, raw TeX '{tex}': {el.describe()}")
        elif el.tag == "mjx-merror":
            msg = el.attrs.get("data-mjx-error") or short(el.text(SKIP_TAGS))
            where = next((a for a in el.ancestors() if "math" in a.classes), el)
            problems.append(f"MathJax TeX error '{msg}': {where.describe()}")
    if typeset < expected_math and not problems:
        problems.append(f"only {typeset} of {expected_math} formulas typeset")
    problems += image_problems(page, dom, static_images)  # those added by scripts
    images = sum(1 for el in dom.iter() if el.tag == "img")
    return problems, f"{typeset}/{expected_math} formulas typeset, {images} images"


@dataclass
class Result:
    name: str
    problems: list[str]
    summary: str = ""
    warnings: list[str] = field(default_factory=list)
    shot: Path | None = None
    seconds: float = 0.0


def with_probe(page: Path) -> Path:
    """A copy of ``page`` beside it (so relative links hold) that carries :data:`PROBE`."""
    html = page.read_text(encoding="utf-8", errors="replace")
    at = html.rfind("</body>")
    html = html[:at] + PROBE + html[at:] if at >= 0 else html + PROBE
    copy = page.with_name(f".check-rendered-{page.name}")
    copy.write_text(html, encoding="utf-8")
    return copy


def probe_report(dom: Element) -> dict | None:
    """What :data:`PROBE` measured in the page, None if it did not run."""
    node = next((el for el in dom.iter() if el.attrs.get("id") == PROBE_ID), None)
    if node is None:
        return None
    try:
        return json.loads(node.text())
    except ValueError:
        return None


def layout_problems(report: dict | None) -> list[str]:
    """Horizontal overflow at the window width: of the page, of tables, of code blocks."""
    if report is None:
        return ["the layout probe did not run (no width measurements)"]
    problems = []
    if report["page"] > report["width"] + 1:
        problems.append(
            f"the page scrolls sideways at {report['width']} px: {report['page']} px wide"
        )
    for item in report["items"]:
        where = f" in #{item['where']}" if item["where"] else ""
        problems.append(
            f"{item['kind']} at {report['width']} px ({item['need']} px needed, "
            f"{item['have']} px shown): <{item['el']}>{where} '{short(item['text'], 50)}'"
        )
    return problems


def check_in_browser(
    chromium: str, html_dir: Path, rel: str, args, expected: int, images: frozenset[str]
) -> Result:
    """Render ``html_dir/rel``; ``expected`` formulas, ``images`` already checked statically."""
    page = html_dir / rel
    shot = args.screenshots / (rel.removesuffix(".html").replace("/", "__") + ".png")
    start = time.monotonic()
    copy = with_probe(page)
    try:
        height = args.height
        for _attempt in range(2):  # a second time for a whole-page shot of FULL_PAGES
            out, _err = run_chromium(
                chromium,
                copy,
                shot,
                budget_ms=args.budget,
                timeout=args.timeout,
                size=f"{args.width},{height}",
            )
            # Line numbers of the dumped DOM would not match the file: ids locate elements.
            dom = parse(out, lines=False)
            report = probe_report(dom)
            if rel not in FULL_PAGES or report is None or report["height"] <= height:
                break
            height = min(report["height"], FULL_PAGE_MAX_HEIGHT)
    except subprocess.TimeoutExpired:
        return Result(rel, [f"chromium timed out after {args.timeout:g} s"])
    except (RuntimeError, OSError) as exc:
        return Result(rel, [str(exc)])
    finally:
        copy.unlink(missing_ok=True)
    problems, summary = rendered_problems(page, dom, expected, images)
    problems += layout_problems(report)
    if not shot.is_file() or shot.stat().st_size == 0:
        problems.append(f"no screenshot written to {shot}")
        shot = None
    return Result(rel, problems, summary, shot=shot, seconds=time.monotonic() - start)


# --- main ------------------------------------------------------------------------------


def resolve_key_pages(html_dir: Path) -> tuple[list[str], list[str]]:
    pages, missing = [], []
    for pattern in KEY_PAGES:
        if "*" in pattern:
            hits = sorted(p.relative_to(html_dir).as_posix() for p in html_dir.glob(pattern))
            if hits:
                pages.append(hits[0])
            else:
                missing.append(pattern)
        elif (html_dir / pattern).is_file():
            pages.append(pattern)
        else:
            missing.append(pattern)
    return pages, missing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pages", nargs="*", help="pages (relative to the build) to check")
    parser.add_argument("--html", type=Path, default=HTML_DIR, help="the built site")
    parser.add_argument("--screenshots", type=Path, default=SHOT_DIR, help="PNG directory")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per page")
    parser.add_argument("--budget", type=int, default=20000, help="virtual ms per page")
    parser.add_argument("--jobs", type=int, default=2, help="browsers at once")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=2400, help="screenshot height")
    parser.add_argument("--max-report", type=int, default=8, help="problems shown per page")
    args = parser.parse_args(argv)
    html_dir = args.html.resolve()

    if not (html_dir / "index.html").is_file():
        print(f"check_rendered: no built site at {html_dir} (run: bash docs/build.sh)")
        return 2
    chromium = find_chromium()
    if chromium is None:
        print(
            "check_rendered: Chromium not found (looked for $CHROMIUM, "
            + ", ".join(CHROMIUM_NAMES)
            + "); install it: apt-get install -y chromium"
        )
        return 2
    version = subprocess.run(
        [chromium, "--version"], capture_output=True, text=True, timeout=30
    ).stdout.strip()
    print(f"check_rendered: {version or chromium}, site {html_dir}")

    failed: dict[str, list[str]] = {}  # page -> its problems, static and in the browser
    # Static checks of every page; remember which pages have math.
    all_pages = sorted(
        rel
        for rel in (p.relative_to(html_dir).as_posix() for p in html_dir.rglob("*.html"))
        if not rel.startswith("_static/")  # the theme's template snippets
        and not Path(rel).name.startswith(".check-rendered-")
    )
    n_math: dict[str, int] = {}
    images_of: dict[str, frozenset[str]] = {}
    warnings: dict[str, list[str]] = {}
    for rel in all_pages:
        dom = parse((html_dir / rel).read_text(encoding="utf-8", errors="replace"))
        problems, warns = static_problems(html_dir / rel, dom)
        n_math[rel] = math_count(dom)
        images_of[rel] = image_urls(dom)
        if warns:
            warnings[rel] = warns
        if problems:
            failed.setdefault(rel, []).extend(problems)
    print(f"static: {len(all_pages)} pages, {len(failed)} with problems")

    if args.pages:
        selected = [p.removeprefix("docs/_build/html/") for p in args.pages]
        missing = [p for p in selected if not (html_dir / p).is_file()]
        selected = [p for p in selected if p not in missing]
    else:
        selected, missing = resolve_key_pages(html_dir)
        selected += [p for p in all_pages if n_math[p] and p not in selected]
    for pattern in missing:
        failed.setdefault(pattern, []).append("page not found in the build")

    if args.screenshots.exists():
        for old in args.screenshots.glob("*.png"):
            old.unlink()
    args.screenshots.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [
            pool.submit(
                check_in_browser,
                chromium,
                html_dir,
                rel,
                args,
                n_math.get(rel, 0),
                images_of.get(rel, frozenset()),
            )
            for rel in selected
        ]
        results = [f.result() for f in futures]
    for res in results:
        status = "FAIL" if res.problems or res.name in failed else "ok  "
        shot = f" -> {res.shot.relative_to(args.screenshots.parent)}" if res.shot else ""
        print(f"{status} {res.name}: {res.summary or 'not rendered'}, {res.seconds:.1f} s{shot}")
        if res.problems:
            failed.setdefault(res.name, []).extend(res.problems)
    print(f"browser: {len(results)} pages in {time.monotonic() - start:.0f} s")

    for rel, warns in warnings.items():
        for w in sorted(set(warns)):
            print(f"warning {rel}: {w}")
    if failed:
        print(f"\ncheck_rendered: FAILED on {len(failed)} page(s)")
        for rel, problems in failed.items():
            print(f"  {rel}: {len(problems)} problem(s)")
            for problem in problems[: args.max_report]:
                print(f"    - {problem}")
            if len(problems) > args.max_report:
                print(f"    - ... and {len(problems) - args.max_report} more")
        return 1
    print(f"check_rendered: OK, {len(results)} pages rendered, screenshots in {args.screenshots}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
