"""Where the shipped agents are looked for: an explicit folder, the environment
variable, the source tree's baselines/ (a clone), else baselines/ under the working
directory (an installed package has no source tree)."""

from pathlib import Path

from pendubot_gym import agents

REPO = Path(__file__).resolve().parents[1]


def test_an_explicit_folder_wins(tmp_path, monkeypatch):
    monkeypatch.setenv(agents.BASELINES_ENV, str(tmp_path / "elsewhere"))
    assert agents.models_dir(tmp_path / "mine") == tmp_path / "mine"
    assert agents.models_dir("rel/models") == Path("rel/models")


def test_the_environment_variable_names_the_baselines_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(agents.BASELINES_ENV, str(tmp_path))
    assert agents.baselines_dir() == tmp_path
    assert agents.models_dir() == tmp_path / "models"


def test_from_a_clone_the_default_is_the_source_trees_baselines(monkeypatch):
    monkeypatch.delenv(agents.BASELINES_ENV, raising=False)
    assert agents.baselines_dir() == REPO / "baselines"
    assert (agents.models_dir() / "PendubotSwingUp-v0" / "scratch.zip").is_file()


def test_from_an_install_the_default_is_under_the_working_directory(tmp_path, monkeypatch):
    site = tmp_path / "site-packages" / "pendubot_gym"
    site.mkdir(parents=True)
    (site.parent / "baselines").mkdir()  # another package's folder of that name
    monkeypatch.delenv(agents.BASELINES_ENV, raising=False)
    monkeypatch.setattr(agents, "__file__", str(site / "agents.py"))
    assert agents.baselines_dir() == Path("baselines")
    monkeypatch.chdir(tmp_path)  # no baselines/ here: no shipped agent is found
    assert agents.load_agent(agents.models_dir(), "PendubotSwingUp-v0", "scratch") is None
