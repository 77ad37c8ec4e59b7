"""Every verb's output paths are checked before any work starts, and an operating system error
that no check foresaw is still a one-line message with exit status 2."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from slam_env.cli import main

LOG = Path(__file__).parents[1] / "dataset" / "fixtures" / "gutmann_small.log"
MRCLAM = Path(__file__).parents[1] / "dataset" / "fixtures" / "mrclam_small"
SHORT = ["--scenario", "thesis_synthetic", "--max-steps", "5"]
GENERATE = ["generate", "--scenario", "thesis_synthetic", "--seed", "0"]
SWEEP = [*SHORT, "--param", "range_noise", "--values", "0.1,0.2", "--estimators", "ekf"]

# verb arguments with {path} for the output under test, the flag that takes it, and the
# function that does the verb's work (it must not be called)
FILE_OUTPUTS = {
    "generate --output": (
        [*GENERATE, "--output", "{path}"],
        "--output",
        "slam_env.dataset.record",
    ),
    "generate --save": (
        [*GENERATE, "--output", "{ok}", "--save", "{path}"],
        "--save",
        "slam_env.dataset.record",
    ),
    "import gutmann --output": (
        ["import", "gutmann", str(LOG), "--output", "{path}"],
        "--output",
        "slam_env.dataset.importers.gutmann.import_gutmann",
    ),
    "import mrclam --output": (
        ["import", "mrclam", str(MRCLAM), "--robot", "1", "--output", "{path}"],
        "--output",
        "slam_env.dataset.importers.mrclam.import_mrclam",
    ),
    "run --json": (
        ["run", "--estimator", "ekf", *SHORT, "--json", "{path}"],
        "--json",
        "slam_env.experiments.montecarlo.monte_carlo",
    ),
    "run --save": (
        ["run", "--estimator", "ekf", *SHORT, "--save", "{path}"],
        "--save",
        "slam_env.experiments.montecarlo.monte_carlo",
    ),
    "compare --json": (
        ["compare", *SHORT, "--json", "{path}"],
        "--json",
        "slam_env.experiments.montecarlo.monte_carlo",
    ),
    "compare --save": (
        ["compare", *SHORT, "--save", "{path}"],
        "--save",
        "slam_env.experiments.montecarlo.monte_carlo",
    ),
    "sweep --json": (
        ["sweep", *SWEEP, "--json", "{path}"],
        "--json",
        "slam_env.experiments.montecarlo.sweep",
    ),
    "sweep --plot": (
        ["sweep", *SWEEP, "--plot", "{path}"],
        "--plot",
        "slam_env.experiments.montecarlo.sweep",
    ),
    "bench --json": (["bench", "sim", "--json", "{path}"], "--json", "slam_env.bench.run"),
}


@pytest.fixture
def no_work(monkeypatch):
    """Make ``target`` (a dotted function name) fail the test if it is called."""

    def forbid(target: str) -> None:
        def refuse(*args, **kwargs):
            raise AssertionError(f"{target} ran before the output path was checked")

        monkeypatch.setattr(target, refuse)

    return forbid


def _fill(arguments: list[str], path: Path, ok: Path) -> list[str]:
    return [argument.format(path=path, ok=ok) for argument in arguments]


def _one_line_error(capsys, verb: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith(f"slam-env {verb}: error: ")
    return err


@pytest.mark.parametrize("case", FILE_OUTPUTS)
def test_a_directory_given_as_an_output_file_is_refused_before_any_work(
    case, tmp_path, capsys, no_work
):
    arguments, flag, work = FILE_OUTPUTS[case]
    no_work(work)
    directory = tmp_path / "existing_directory"
    directory.mkdir()
    assert main(_fill(arguments, directory, tmp_path / "ok.npz")) == 2
    err = _one_line_error(capsys, arguments[0])
    assert f"{flag} {directory}: is a directory; expected the path of a file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing_directory"]


@pytest.mark.parametrize("case", FILE_OUTPUTS)
def test_an_output_file_under_a_plain_file_is_refused_before_any_work(
    case, tmp_path, capsys, no_work
):
    arguments, flag, work = FILE_OUTPUTS[case]
    no_work(work)
    blocker = tmp_path / "plain_file"
    blocker.write_text("keep me")
    target = blocker / "missing" / "out.file"
    assert main(_fill(arguments, target, tmp_path / "ok.npz")) == 2
    err = _one_line_error(capsys, arguments[0])
    assert f"{flag} {target}: {blocker} is not a directory" in err
    assert blocker.read_text() == "keep me"


def test_reproduce_refuses_a_file_or_a_blocked_report_before_running_anything(
    tmp_path, capsys, no_work
):
    no_work("slam_env.experiments.thesis.report.monte_carlo")
    existing = tmp_path / "existing_file"
    existing.write_text("keep me")
    assert main(["reproduce", "--quick", "--output", str(existing)]) == 2
    err = _one_line_error(capsys, "reproduce")
    assert f"--output {existing}: is a file; expected a directory" in err
    assert main(["reproduce", "--quick", "--output", str(existing / "report")]) == 2
    assert f"{existing} is not a directory" in _one_line_error(capsys, "reproduce")
    report = tmp_path / "report"
    (report / "figure_5_3.png").mkdir(parents=True)  # one of the files it would write
    assert main(["reproduce", "--quick", "--output", str(report)]) == 2
    err = _one_line_error(capsys, "reproduce")
    assert f"{report / 'figure_5_3.png'}: is a directory" in err
    assert existing.read_text() == "keep me"


def test_an_unforeseen_os_error_is_one_line_naming_the_path(tmp_path, capsys, monkeypatch):
    path = tmp_path / "log.npz"

    def disk_full(dataset, target):
        raise OSError(errno.ENOSPC, "No space left on device", str(target))

    monkeypatch.setattr("slam_env.dataset.Dataset.save", disk_full)
    assert main(["import", "gutmann", str(LOG), "--output", str(path)]) == 2
    err = _one_line_error(capsys, "import")
    assert err == f"slam-env import: error: {path}: No space left on device\n"


def test_an_output_on_the_input_is_refused_before_any_work(tmp_path, capsys, no_work):
    dataset = tmp_path / "data.npz"
    assert (
        main([*GENERATE, "--output", str(dataset), "--quiet", "--set", "max_episode_steps=3"]) == 0
    )
    before = dataset.read_bytes()
    link = tmp_path / "link.npz"
    link.symlink_to(dataset)
    no_work("slam_env.experiments.montecarlo.monte_carlo")
    for output in (dataset, link):
        arguments = ["run", "--estimator", "ekf", "--dataset", str(dataset), "--json", str(output)]
        assert main(arguments) == 2
        err = _one_line_error(capsys, "run")
        assert f"--json {output}: the same file as --dataset {dataset} (the input)" in err
    assert dataset.read_bytes() == before


def test_two_outputs_on_one_file_are_refused_before_any_work(tmp_path, capsys, no_work):
    no_work("slam_env.dataset.record")
    target = tmp_path / "both"
    assert main([*GENERATE, "--output", str(target), "--save", str(target)]) == 2
    err = _one_line_error(capsys, "generate")
    assert f"--save {target}: the same file as --output {target} (another output)" in err
    assert list(tmp_path.iterdir()) == []


def test_an_existing_output_is_replaced_and_said_so(tmp_path, capsys):
    output = tmp_path / "episode.npz"
    arguments = [*GENERATE, "--output", str(output), "--set", "max_episode_steps=3"]
    assert main(arguments) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"wrote {output}"
    assert main(arguments) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"replaced {output}"


@pytest.mark.parametrize("verb", [["generate"], ["import", "mrclam"], ["run"], ["bench"]])
def test_the_help_says_that_outputs_are_replaced(verb, capsys):
    with pytest.raises(SystemExit):
        main([*verb, "--help"])
    assert "an existing file is replaced" in " ".join(capsys.readouterr().out.split())
