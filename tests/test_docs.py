"""The README and docs/ stay usable: every relative link resolves, the README stays short and starts with the two
commands (the second is what CI runs), and its three "add a ..." examples work as printed."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT

README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").rglob("*.md"))]
# Pages another branch writes; links to them may dangle until it is merged (then delete the entry).
PENDING: set[str] = set()
MAX_README_LINES = 150

FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE_SPAN = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]\n]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*$", re.M)


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code (brackets in code are not links)."""
    return CODE_SPAN.sub("", FENCE.sub("", text))


def _anchors(page: Path) -> set[str]:
    """GitHub's heading anchors of ``page``: lower case, punctuation dropped, spaces to hyphens."""
    out: set[str] = set()
    for title in HEADING.findall(FENCE.sub("", page.read_text())):
        slug = re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")
        n, candidate = 0, slug
        while candidate in out:
            n += 1
            candidate = f"{slug}-{n}"
        out.add(candidate)
    return out


def _links(page: Path) -> list[str]:
    return [t for t in LINK.findall(_prose(page.read_text())) if not re.match(r"[a-z][a-z0-9+.-]*:", t)]


def _code_blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.S | re.M)


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_relative_link_points_at_an_existing_file_and_heading(page: Path) -> None:
    broken = []
    for target in _links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        rel = file.relative_to(ROOT).as_posix() if file.is_relative_to(ROOT) else str(file)
        if not file.exists():
            if rel not in PENDING:
                broken.append(f"{target}: no file {rel}")
        elif anchor and (file.is_dir() or anchor not in _anchors(file)):
            broken.append(f"{target}: no heading #{anchor} in {rel}")
    assert not broken, f"{page.relative_to(ROOT)}: fix these links: {broken}"


def test_the_docs_link_every_page_at_least_once() -> None:
    linked = {(p.parent / t.partition("#")[0]).resolve() for p in PAGES for t in _links(p) if t.partition("#")[0]}
    orphans = [str(p.relative_to(ROOT)) for p in PAGES[1:] if p.resolve() not in linked]
    assert not orphans, f"no page links to {orphans}: add them to the README's Reference table"


def test_pending_pages_are_still_missing() -> None:
    landed = sorted(p for p in PENDING if (ROOT / p).exists())
    assert not landed, f"{landed} exist now: delete them from PENDING in tests/test_docs.py so their links are checked"


def test_readme_is_short_and_starts_with_the_demo_and_the_ci_test_command() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= MAX_README_LINES, "move reference material from README.md into docs/"
    first, second = _code_blocks(text, "bash")[:2]
    assert text.index(first) < text.index("\n## "), "the two commands come before the first section"
    assert "main.py --headless" in first and "--record recordings/demo.rrd" in first
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert second.strip() == ci, "CI (.ci/run) must run exactly the README's test command"


def _readme_example(marker: str) -> dict[str, object]:
    """Run the README's Python example whose first line names ``marker`` and return its namespace.

    ``dont_inherit``: without this file's ``from __future__ import annotations`` the example's dataclass annotations
    stay real types, as they are when the example is saved as its own module.
    """
    (block,) = [b for b in _code_blocks(README.read_text(), "python") if marker in b.splitlines()[0]]
    namespace: dict[str, object] = {"__name__": marker}
    exec(compile(block, f"README.md ({marker})", "exec", dont_inherit=True), namespace)  # our own README's example
    return namespace


def test_the_readme_driver_example_holds_the_dead_man_and_sways_by_its_flag() -> None:
    from app.core.errors import ConfigError
    from drivers.base import DriverContext

    example = _readme_example("drivers/sway.py")
    plugin, config_class = example["PLUGIN"], example["SwayConfig"]
    ctx = DriverContext(("j1",), np.zeros(1), np.ones(1), np.zeros(1))
    assert plugin.make(ctx).amplitude == 0.5, "no config: the defaults"
    driver = plugin.make(replace(ctx, config=config_class(amplitude=0.3)))
    assert driver.health.state == "disconnected"
    driver.connect()
    cmd = driver.poll(np.pi / 2, None)
    assert driver.health.state == "ok" and cmd.enable and cmd.timestamp_s == np.pi / 2
    assert cmd.twist == pytest.approx((0.3, 0.0, 0.0, 0.0, 0.0, 0.0))
    driver.disconnect()
    assert driver.health.state == "disconnected"
    with pytest.raises(ConfigError, match="--sway-amplitude"):
        config_class(amplitude=2.0)


def test_the_readme_resolver_example_serves_the_twist() -> None:
    from app.control.resolvers.base import ResolverInput

    resolver = _readme_example("app/control/resolvers/lstsq.py")["LstsqResolver"]()
    rng = np.random.default_rng(0)
    jac, twist, n = rng.normal(size=(6, 7)), rng.normal(size=6), 7
    problem = ResolverInput(jac, twist, np.zeros(n), -np.ones(n), np.ones(n), np.ones(n), 0.01)
    np.testing.assert_allclose(jac @ resolver.solve(problem).qd, twist, atol=1e-9)


def test_the_readme_world_example_runs_to_success_with_the_scripted_operator() -> None:
    from app.core.config import SessionConfig
    from app.session.loop import Session

    world = _readme_example("worlds/block.py")["PLUGIN"].make()
    with Session(SessionConfig(world="empty", actuators="ideal", duration_s=15.0), world=world) as session:
        metrics = session.run()
    assert metrics["end_reason"] == "success" and metrics["success"], metrics["task"]
