"""The README's promises: its Python example runs, and its two quick-start commands are the
ones CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.DOTALL)


def test_the_python_example_runs_and_tracks_the_robot(capsys):
    (example,) = _blocks("python")
    exec(compile(example, "README.md", "exec"), {})
    error = float(capsys.readouterr().out.split(":")[-1])
    assert error < 0.1


def test_the_quick_start_has_two_commands_and_ci_runs_the_test_command():
    commands = [block.strip() for block in _blocks("bash")]
    assert len(commands) == 2
    main, tests = commands
    assert "pip install ." in main and "slam-env compare --scenario gutmann" in main
    assert "--save gutmann.rrd" in main
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    install, test_command = tests.split("&& pip install ", 1)[1].split(" && ")
    assert f"pip install {install}" in ci
    assert test_command in ci


def test_the_project_stands_alone_citing_its_own_docs():
    """README, docs, messages and generated reports cite pages of docs/, never a design file
    or a shared folder outside the repository."""
    texts = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for package in ("slam_env", "scenarios", "estimators", "examples"):
        texts += sorted((ROOT / package).rglob("*.py"))
    for path in texts:
        text = path.read_text(encoding="utf-8")
        for outside in ("DESIGN.md", "../shared", "shared/datasets", "shared/seeds"):
            assert outside not in text, f"{path.relative_to(ROOT)} cites {outside}"
    for page in ("errata.md", "field.md"):
        assert f"docs/{page}" in README, f"the README does not point at docs/{page}"
