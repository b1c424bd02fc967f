"""The documentation: the generated pages are what their scripts write now, they list every
option and every results file, the README stays short, relative links resolve, and the
site builds with ``mkdocs build --strict`` (where MkDocs is installed: CI installs it)."""

import dataclasses
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _script(name):
    spec = importlib.util.spec_from_file_location(f"docs_{name}", DOCS / f"{name}.py")
    if str(DOCS) not in sys.path:
        sys.path.insert(0, str(DOCS))      # the generators import docs/pages.py
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _section(text, name):
    m = re.search(rf"\[start:{re.escape(name)}\] -->\n(.*?)<!-- --8<-- \[end:{re.escape(name)}\]", text, re.S)
    assert m, f"no section {name!r} on the page"
    return m.group(1)


@pytest.mark.parametrize("script", ["gen_options", "gen_results"])
def test_generated_page_is_current(script):
    """A fresh process writes exactly the committed page (make docs regenerates it)."""
    proc = subprocess.run([sys.executable, str(DOCS / f"{script}.py"), "--check"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_options_page_lists_every_field_with_its_default():
    from trajtrack.controllers.cec_settings import CECSettings
    from trajtrack.controllers.gpi.settings import GPISettings, SolverSettings
    from trajtrack.controllers.hybrid import HybridSettings
    from trajtrack.controllers.registry import settings_of
    from trajtrack.controllers.simple import SimpleSettings

    gen = _script("gen_options")
    page = (DOCS / "reference" / "options.md").read_text(encoding="utf-8")
    assert set(gen.builtin_controllers()) >= {"simple", "cec", "gpi", "hybrid"}
    # the settings classes' own fields; a nested settings field is documented through its fields
    fields = {
        "simple": [f.name for f in dataclasses.fields(SimpleSettings)],
        "cec": [f.name for f in dataclasses.fields(CECSettings)],
        "gpi": [f.name for f in dataclasses.fields(GPISettings) if f.name != "solver"]
               + [f.name for f in dataclasses.fields(SolverSettings)],
        "hybrid": [f.name for f in dataclasses.fields(HybridSettings) if f.name != "cec"]
                  + [f.name for f in dataclasses.fields(CECSettings)],
    }
    for name in gen.builtin_controllers():
        settings = settings_of(name)
        section, defaults = _section(page, name), settings()
        names = set(fields.get(name, [])) | set(settings.option_names())
        for option in names:
            row = f"| `{option}` | `{gen.shown(defaults.option(option))}` |"
            assert row in section, f"{name}: no row {row!r}"


def test_options_page_lists_plant_parameters_and_the_family():
    from trajtrack.plants import MujocoParams
    from trajtrack.scenarios import Family

    page = (DOCS / "reference" / "options.md").read_text(encoding="utf-8")
    for cls, section in ((MujocoParams, "plant-mujoco"), (Family, "family")):
        text = _section(page, section)
        for f in dataclasses.fields(cls):
            if f.init:
                assert f"| `{f.name}` |" in text, f"{section}: {f.name}"


def test_results_page_lists_every_results_file():
    page = (DOCS / "results.md").read_text(encoding="utf-8")
    files = sorted((ROOT / "benchmarks" / "results").glob("*.md"))
    assert files
    for path in files:
        assert f"## {path.name}\n" in page, path.name
        assert f"](../benchmarks/results/{path.name})" in page, path.name


def test_results_page_names_each_files_command():
    gen = _script("gen_results")
    for path in gen.results_files():
        info = gen.read(path)
        assert info.title and info.headline, path.name


def test_readme_is_short():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines"


def _links(text):
    """The link targets of Markdown text, code blocks and code spans left out."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.findall(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", text)


def test_relative_links_point_to_files():
    pages = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]
    bad = []
    for page in pages:
        for target in _links(page.read_text(encoding="utf-8")):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            if not (page.parent / path).exists():
                bad.append(f"{page.relative_to(ROOT)}: {target}")
    assert not bad, "\n".join(bad)


def test_metrics_page_lists_every_key():
    from trajtrack.metrics import Official, RunMetrics, StepTimes, Tracking

    page = (DOCS / "metrics.md").read_text(encoding="utf-8")
    for cls in (RunMetrics, Official, Tracking, StepTimes):
        for f in dataclasses.fields(cls):
            assert re.search(rf"`(?:[\w.]+\.)?{f.name}(?:\.[\w.]+)?`", page), f"{cls.__name__}.{f.name}"


def test_scenarios_page_lists_every_key():
    from trajtrack.references import REFERENCES
    from trajtrack.scenario import CONTROL_KEYS, SCENARIO_KEYS
    from trajtrack.shapes import SHAPES
    from trajtrack.weights import Weights

    page = (DOCS / "scenarios.md").read_text(encoding="utf-8")
    keys = [*SCENARIO_KEYS, *CONTROL_KEYS, "x", "y", "kind", *(f.name for f in dataclasses.fields(Weights))]
    for kinds in (REFERENCES, SHAPES):
        for kind, cls in kinds.items():
            if not cls.__module__.startswith("trajtrack."):
                continue                       # a kind another test registered (tests/test_shapes.py)
            assert f'`"{kind}"`' in page, kind
            keys += [f.name for f in dataclasses.fields(cls) if f.init]
    for key in keys:
        assert f"`{key}`" in page, key


def test_site_builds_strict(tmp_path):
    pytest.importorskip("mkdocs", reason="MkDocs is not installed (pip install -e '.[docs]'; CI installs it)")
    pytest.importorskip("material", reason="mkdocs-material is not installed (pip install -e '.[docs]')")
    pytest.importorskip("mkdocstrings_handlers.python", reason="mkdocstrings-python is not installed")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert (tmp_path / "site" / "reference" / "options" / "index.html").is_file()
    assert (tmp_path / "site" / "benchmarks" / "results" / "safety" / "index.html").is_file()
