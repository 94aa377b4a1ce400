"""The API reference docs/api.md is generated from the docstrings (docs/make_api.py): the
committed page must be what the generator writes now, and every public function and class
(the ``__all__`` of mesh_sim, reduced_model, pipeline and their public submodules) must
have a docstring of its own for it to show."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _make_api():
    spec = importlib.util.spec_from_file_location("make_api", ROOT / "docs" / "make_api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_public_function_and_class_has_a_docstring():
    assert _make_api().undocumented() == []


def test_committed_api_page_is_up_to_date():
    make_api = _make_api()
    committed = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    assert committed == make_api.api_text(), "docs/api.md is stale: run python docs/make_api.py"


def test_the_page_lists_the_package_exports_and_where_they_live():
    """Spot checks of the generated text against the packages (not against itself): a
    lazily exported name links to its defining module's heading, and that heading exists."""
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    assert "(#reduced_modelobservablesclassify)" in text
    assert "### `reduced_model.observables.classify`" in text
    assert "### `pipeline.scenes.scene.load_scene`" in text
    assert "`class Accuracy(method: 'str' = 'auto'" in text
    assert "<repo>" in text and str(ROOT) not in text


def test_the_generator_cuts_the_first_paragraph():
    make_api = _make_api()
    assert make_api.first_paragraph("""One line
        and its continuation.

        Second paragraph.""") == "One line and its continuation."
    assert make_api.first_paragraph(None) == ""
