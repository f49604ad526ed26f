"""The documentation agrees with the code and with itself: the generated tables are those the
code makes, every relative link and anchor of README.md and docs/ resolves, the site builds
with ``mkdocs build --strict``, and the pages' Python examples run.

Fenced ``python`` blocks are complete programs and run here (from a folder outside the
checkout, as a pip-installed user would); ``py`` blocks are sketches of an API (names left
to the reader) and are only shown. docs/extending.md's blocks are modules of a package and
run in tests/test_extending.py.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest
from test_readme import run_block

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
PAGES = sorted(DOCS.rglob("*.md"))
#: The pages whose Python blocks another test runs.
RUN_ELSEWHERE = {DOCS / "extending.md"}
FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)


def _tool():
    spec = importlib.util.spec_from_file_location("doc_tables", ROOT / "tools" / "doc_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------------ generated tables
def test_generated_tables_are_the_codes():
    """`tools/doc_tables.py --check` in a fresh process (its registries hold the built-ins
    only): every marked region equals the table the code makes today."""
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "doc_tables.py"), "--check"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr + out.stdout
    regions = int(re.match(r"(\d+) generated regions", out.stdout).group(1))
    assert regions >= 8, out.stdout  # README (3), docs/env.md, the scout_rover_v0 docstring


def test_a_stale_table_is_rewritten():
    tool = _tool()
    stale = ("intro\n<!-- BEGIN generated: rewards -->\n| role | term |\n| scout | gone |\n"
             "<!-- END generated: rewards -->\noutro\n")
    new = tool.rewrite(stale, "test", {})
    assert new != stale and "`rewards.rover.w_progress`" in new and "gone" not in new
    assert new.startswith("intro\n") and new.endswith("<!-- END generated: rewards -->\noutro\n")
    assert tool.rewrite(new, "test", {}) == new
    with pytest.raises(ValueError, match="unknown generated table"):
        tool.rewrite("<!-- BEGIN generated: nope -->\n<!-- END generated: nope -->", "t", {})
    with pytest.raises(ValueError, match="has no"):
        tool.rewrite("<!-- BEGIN generated: rewards -->\n", "t", {})


def test_the_env_docstring_carries_the_spaces_and_rewards():
    from lsrc_env import scout_rover_v0
    from lsrc_env.env.reward import REWARD_TERMS

    doc = scout_rover_v0.__doc__
    assert "<!-- BEGIN generated: spaces -->" in doc and "<!-- BEGIN generated: rewards -->" in doc
    for role, terms in REWARD_TERMS.items():
        for name, term in terms.items():
            if term.fn.__module__ == "lsrc_env.env.reward":
                assert f"`rewards.{role}.w_{name}`" in doc
    env = scout_rover_v0.parallel_env("white_sands")
    for agent in env.possible_agents:
        assert f": {env.observation_space(agent).shape[0]} at k = 11 |" in doc


# ------------------------------------------------------------------------------- the links
def _prose(text: str) -> str:
    """The text without fenced blocks and inline code (their brackets are not links)."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def _heading_text(raw: str) -> str:
    """A heading as rendered text: code spans, emphasis and links reduced to their text."""
    raw = re.sub(r"\s*\{[^}]*\}\s*$", "", raw)  # attr_list: {#id .class}
    raw = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", raw)
    return raw.replace("`", "").replace("**", "").replace("*", "")


def mkdocs_slug(text: str) -> str:
    """Python-Markdown's toc slug (what the site's anchors are)."""
    value = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    value = re.sub(r"[^\w\s-]", "", value).strip().lower()
    return re.sub(r"[-\s]+", "-", value)


def github_slug(text: str) -> str:
    """GitHub's heading anchor (what README.md's links are read with)."""
    value = re.sub(r"[^\w\- ]", "", text.lower())
    return value.replace(" ", "-")


def anchors(path: Path, slug) -> set[str]:
    """Every heading anchor of a Markdown file (repeated headings get _1 / -1 suffixes, both
    forms accepted), and explicit ``{#id}`` ones."""
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    out: set[str] = set()
    seen: dict[str, int] = {}
    for m in HEADING.finditer(text):
        explicit = re.search(r"\{[^}]*#([\w-]+)[^}]*\}\s*$", m.group(2))
        if explicit:
            out.add(explicit.group(1))
        s = slug(_heading_text(m.group(2)))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.update({s} if n == 0 else {f"{s}_{n}", f"{s}-{n}"})
    return out


def links(path: Path) -> list[str]:
    return LINK.findall(_prose(path.read_text(encoding="utf-8")))


def _check_link(source: Path, target: str, slug, root: Path = ROOT, docs: Path = DOCS
                ) -> str | None:
    """None if ``target`` (relative, as written in ``source``) resolves, else the problem."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("//"):
        return None  # an absolute URL: not checked offline
    path_part, _, anchor = target.partition("#")
    dest = (source.parent / path_part).resolve() if path_part else source
    if not dest.exists():
        return f"{target}: {dest} does not exist"
    if path_part and not dest.is_relative_to(root):
        return f"{target}: outside the repository"
    if source.is_relative_to(docs) and not dest.is_relative_to(docs):
        return f"{target}: a site page links outside docs/ (not in the built site)"
    if anchor:
        if dest.suffix != ".md":
            return f"{target}: an anchor into a file that is not Markdown"
        if anchor not in anchors(dest, slug):
            return f"{target}: no heading with the anchor #{anchor} in {dest.name}"
    return None


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_anchor_resolves(page):
    slug = github_slug if page == README else mkdocs_slug
    found = links(page)
    problems = [p for t in found if (p := _check_link(page, t, slug))]
    assert not problems, "\n".join(problems)


def test_the_link_check_finds_broken_links(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    page = docs / "page.md"
    (docs / "other.md").write_text("# Other\n\n## The `x` part (m)\n\n## Again\n\n## Again\n",
                                   encoding="utf-8")
    (tmp_path / "README.md").write_text("# Readme\n", encoding="utf-8")

    def check(target):
        return _check_link(page, target, mkdocs_slug, tmp_path, docs)

    assert check("other.md#the-x-part-m") is None
    assert check("other.md#again_1") is None
    assert "no heading" in check("other.md#missing")
    assert "does not exist" in check("gone.md")
    assert "outside docs/" in check("../README.md")
    assert check("https://example.org/x#y") is None
    text = "see [a](b.md) and `[c](d.md)` and ![e](f.png)\n```\n[g](h.md)\n```\n"
    assert LINK.findall(_prose(text)) == ["b.md", "f.png"]


def test_slugs_match_the_renderers():
    # Python-Markdown (the site) folds to ASCII (² is 2, α is dropped) and drops punctuation.
    assert mkdocs_slug("Sensing: one footstep → α̂_z and R²") == "sensing-one-footstep-_z-and-r2"
    assert github_slug("Mission: the main job") == "mission-the-main-job"
    assert mkdocs_slug("Closed loop and teams") == github_slug("Closed loop and teams")


# ------------------------------------------------------------------------------ the site
def test_the_site_builds_strict(tmp_path):
    if importlib.util.find_spec("mkdocs") is None:
        pytest.skip("mkdocs is not installed (it is in the dev extra: make install)")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                          str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-4000:]
    site = tmp_path / "site"
    for page in ["index.html", "env/index.html", "physics/terramechanics/index.html",
                 "api/scout_rover_v0/index.html", "api/env/index.html"]:
        assert (site / page).is_file(), page
    # The API pages are rendered from the docstrings, not left as ::: directives.
    api = (site / "api" / "env" / "index.html").read_text(encoding="utf-8")
    assert ":::" not in api
    assert 'id="lsrc_env.env.reward.reward_term"' in api
    assert 'id="lsrc_env.env.core.ScoutRoverCore.step"' in api


# -------------------------------------------------------------------------- the examples
BLOCKS = [(page, i, block) for page in PAGES if page not in RUN_ELSEWHERE
          for i, block in enumerate(re.findall(r"^```python\n(.*?)^```", page.read_text(
              encoding="utf-8"), re.S | re.M))]


@pytest.mark.parametrize("page, index, source", BLOCKS,
                         ids=[f"{p.relative_to(DOCS)}-{i}" for p, i, _ in BLOCKS])
def test_page_example_runs(page, index, source, monkeypatch, tmp_path):
    pytest.importorskip("stable_baselines3") if "stable_baselines3" in source else None
    run_block(source, f"{page.relative_to(ROOT)} example {index}", tmp_path, monkeypatch)
