"""Sweeps: the bundled sweep files validate; a small sweep runs, summarises, logs and resumes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import etsearch.experiments.sweep as sweep_module
from etsearch import ExecutorError, ScenarioError, load_scenario, scenarios_dir
from etsearch.experiments.sweep import (
    RUNS_FILE,
    job_key,
    load_sweep,
    read_runs,
    run_sweep,
    sweep_table_markdown,
)
from helpers import whole_run, write_small_sweep

SWEEPS = sorted((scenarios_dir() / "sweeps").glob("*.yaml"))


def test_the_papers_sweeps_ship() -> None:
    names = {p.stem for p in SWEEPS}
    assert {"fig22_e_threshold", "table2_k_est", "table3_k_sd"} <= names


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.stem)
def test_bundled_sweeps_validate(path: Path) -> None:
    cfg, scenario = load_sweep(path)
    assert len(cfg.seed_list()) >= 20
    for combo in cfg.combinations():
        overrides = [f"{k}={json.dumps(v)}" for k, v in {**cfg.set, **combo}.items()]
        load_scenario(scenario, overrides)


@pytest.mark.slow
def test_small_sweep_runs_and_summarises(tmp_path: Path) -> None:
    stages: set[str] = set()
    result = run_sweep(
        write_small_sweep(tmp_path), workers=2, progress=lambda s, d, n: stages.add(s)
    ).to_dict()
    assert stages == {"runs"}
    assert [row["policy.k_sd"] for row in result["rows"]] == [5.0, 50.0]
    for row in result["rows"]:
        assert row["runs"] == 3
        assert 0.0 <= row["reached_fraction"] <= 1.0
        assert row["iterations"] >= 0 and row["avg_dis_new_m"] >= 0
    assert len(result["runs"]) == 6
    # Parallel and serial sweeps agree run by run.
    serial = run_sweep(write_small_sweep(tmp_path), workers=1).to_dict()
    assert serial["runs"] == result["runs"]
    table = sweep_table_markdown(result)
    assert table.count("\n") == 4 and "Avg_Dis_new" in table


@pytest.mark.slow
def test_sweep_cli_writes_the_table(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "sweep",
            str(write_small_sweep(tmp_path)),
            "--workers",
            "2",
            "--out",
            str(tmp_path / "o"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["rows"]
    assert (tmp_path / "o" / "sweep.json").is_file() and (tmp_path / "o" / "sweep.md").is_file()


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        ({"seeds": 2}, "scenario: Field required"),
        ({"scenario": "nope.yaml"}, "not found"),
        ({"scenario": "x.yaml", "bogus": 1}, "bogus: Extra inputs"),
        (
            {"scenario": str(scenarios_dir() / "paper_fig22.yaml"), "vary": {"policy.k_est": []}},
            "at least one value",
        ),
    ],
)
def test_bad_sweep_files(tmp_path: Path, content: dict, pattern: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(content))
    with pytest.raises(ScenarioError, match=pattern):
        load_sweep(path)


def test_bad_override_in_a_sweep_is_caught_before_running(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "scenario": str(scenarios_dir() / "paper_fig22.yaml"),
                "seeds": 1,
                "vary": {"policy.k_est": [-1.0]},
            }
        )
    )
    with pytest.raises(ScenarioError, match=r"policy\.k_est = -1\.0"):
        run_sweep(path, workers=1)


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def _run_ticks(calls: list[tuple[str, int, int]]) -> list[int]:
    return [done for stage, done, _ in calls if stage == "runs"]


def test_each_run_is_logged_and_a_killed_sweep_resumes(tmp_path: Path) -> None:
    path, out = write_small_sweep(tmp_path), tmp_path / "out"
    full = run_sweep(path, workers=1, out_dir=out).to_dict()
    log = out / RUNS_FILE
    entries = _lines(log)
    assert len(entries) == 6 and len({e["key"] for e in entries}) == 6
    assert [e["seed"] for e in entries] == [0, 1, 2, 0, 1, 2]
    assert entries[3]["overrides"]["policy.k_sd"] == 50.0
    # A kill: two whole lines survive, the third was half written.
    text = log.read_text(encoding="utf-8").splitlines(keepends=True)
    log.write_text("".join(text[:2]) + text[2][: len(text[2]) // 2], encoding="utf-8")
    calls: list[tuple[str, int, int]] = []
    resumed = run_sweep(
        path, workers=1, out_dir=out, resume=True, progress=lambda *a: calls.append(a)
    ).to_dict()
    assert _run_ticks(calls) == [3, 4, 5, 6]  # only the 4 missing runs, counted after the 2 kept
    assert resumed["rows"] == full["rows"]
    assert resumed["runs"] == full["runs"]
    after = _lines(log)  # every line parses again: the half line is gone
    assert sorted(e["key"] for e in after) == sorted(e["key"] for e in entries)
    # Nothing left to do: nothing runs, same answer.
    calls.clear()
    again = run_sweep(
        path, workers=1, out_dir=out, resume=True, progress=lambda *a: calls.append(a)
    ).to_dict()
    assert _run_ticks(calls) == [] and again["rows"] == full["rows"]
    assert len(_lines(log)) == 6


def test_without_resume_the_run_log_is_replaced(tmp_path: Path) -> None:
    path, out = write_small_sweep(tmp_path), tmp_path / "out"
    out.mkdir()
    (out / RUNS_FILE).write_text('{"key": "stale", "run": {}}\n{"half', encoding="utf-8")
    run_sweep(path, workers=1, out_dir=out)
    entries = _lines(out / RUNS_FILE)
    assert len(entries) == 6 and "stale" not in {e["key"] for e in entries}


def test_a_failed_run_keeps_the_finished_ones_for_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path, out = write_small_sweep(tmp_path), tmp_path / "out"
    real = sweep_module._one_run

    def broken(job):  # the fifth run fails for good
        if job[1][-2:] == ["policy.k_sd=50.0", "seed=1"]:
            raise RuntimeError("node lost")
        return real(job)

    monkeypatch.setattr(sweep_module, "_one_run", broken)
    with pytest.raises(ExecutorError, match=r"job 4 of 6 failed after 2 attempt\(s\)"):
        run_sweep(path, workers=1, out_dir=out, retries=1)
    assert len(_lines(out / RUNS_FILE)) == 4
    monkeypatch.setattr(sweep_module, "_one_run", real)
    calls: list[tuple[str, int, int]] = []
    resumed = run_sweep(
        path, workers=1, out_dir=out, resume=True, progress=lambda *a: calls.append(a)
    ).to_dict()
    assert _run_ticks(calls) == [5, 6]
    assert resumed["runs"] == run_sweep(path, workers=1).to_dict()["runs"]


def test_job_keys_are_stable_and_distinct() -> None:
    a = job_key("abc", {"policy.k_sd": 5.0, "energy.samples": 32}, 0)
    assert a == job_key("abc", {"energy.samples": 32, "policy.k_sd": 5.0}, 0)  # order-free
    assert len({a, job_key("abc", {"policy.k_sd": 5.0, "energy.samples": 32}, 1),
                job_key("abd", {"policy.k_sd": 5.0, "energy.samples": 32}, 0),
                job_key("abc", {"policy.k_sd": 50.0, "energy.samples": 32}, 0)}) == 4  # fmt: skip


def test_read_runs_skips_broken_lines(tmp_path: Path) -> None:
    log = tmp_path / RUNS_FILE
    first, second = whole_run(iterations=1), whole_run(iterations=2)
    log.write_text(
        json.dumps({"key": "a", "run": first})
        + '\nnot json\n[1]\n{"key": "a", "run": {"x": 2}}\n'
        + json.dumps({"key": "a", "run": second})
        + '\n{"key": "b"',
        encoding="utf-8",
    )
    assert read_runs(log) == {"a": {"key": "a", "run": first}}
    assert read_runs(tmp_path / "missing.jsonl") == {}


def test_resume_needs_an_output_folder(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="resume needs out_dir"):
        run_sweep(write_small_sweep(tmp_path), resume=True)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "etsearch", "sweep", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_sweep_cli_resume(tmp_path: Path) -> None:
    path, out = str(write_small_sweep(tmp_path)), str(tmp_path / "o")
    first = _cli(path, "--workers", "1", "--out", out, "--json")
    assert first.returncode == 0, first.stderr
    assert len(_lines(tmp_path / "o" / RUNS_FILE)) == 6
    again = _cli(path, "--workers", "1", "--out", out, "--json", "--resume")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout) == json.loads(first.stdout)


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["--executor", "dask"], "'dask' is not one of 'local', 'ray'"),
        (["--address", "auto"], "only used with --executor ray"),
    ],
)
def test_sweep_cli_bad_executor_options(tmp_path: Path, args: list[str], pattern: str) -> None:
    out = _cli(str(write_small_sweep(tmp_path)), *args)
    assert out.returncode == 2
    assert pattern in out.stderr and "Traceback" not in out.stderr


def test_set_and_seeds_act_like_the_same_keys_in_the_file(tmp_path: Path) -> None:
    path = write_small_sweep(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["seeds"] = 2
    data["set"]["policy.k_est"] = 10
    edited = tmp_path / "edited.yaml"
    edited.write_text(yaml.safe_dump(data))
    by_flags = run_sweep(path, workers=1, overrides=["policy.k_est=10"], seeds=2).to_dict()
    by_file = run_sweep(edited, workers=1).to_dict()
    assert by_flags["seeds"] == [0, 1] and by_flags["set"]["policy.k_est"] == 10
    assert by_flags["runs"] == by_file["runs"]
    # The same effective overrides give the same job keys, so --resume finds the runs.
    sha = "0" * 64
    assert job_key(sha, {**data["set"]}, 0) == job_key(sha, {**by_flags["set"]}, 0)


@pytest.mark.parametrize(
    ("overrides", "seeds", "pattern"),
    [
        (["policy.k_sd=3"], None, r"varies policy\.k_sd over \[5\.0, 50\.0\]"),
        (["policy.k_est"], None, "expected section.field=value"),
        ([], 0, "--seeds 0: need a number of seeds from 1 to 100000"),
        (["policy.k_est=-2"], None, r"policy\.k_est = -2"),
    ],
)
def test_bad_set_or_seeds_are_refused_before_running(
    tmp_path: Path, overrides: list[str], seeds: int | None, pattern: str
) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        run_sweep(write_small_sweep(tmp_path), workers=1, overrides=overrides, seeds=seeds)


def test_sweep_cli_set_and_seeds(tmp_path: Path) -> None:
    path, out = str(write_small_sweep(tmp_path)), str(tmp_path / "o")
    done = _cli(path, "--workers", "1", "--out", out, "--seeds", "1",
                "--set", "policy.k_est=10", "--json")  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["seeds"] == [0] and result["set"]["policy.k_est"] == 10
    assert [row["runs"] for row in result["rows"]] == [1, 1]
    bad = _cli(path, "--set", "policy.k_sd=3")
    assert bad.returncode == 2 and "varies policy.k_sd" in bad.stderr


def test_ctrl_c_on_a_sweep_tells_how_to_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from etsearch.cli import main

    out = tmp_path / "o"

    def interrupted(*args: object, **kwargs: object) -> None:
        out.mkdir(exist_ok=True)  # the CLI has checked (and made) the output folder
        (out / RUNS_FILE).write_text(json.dumps({"key": "k", "run": whole_run()}) + "\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_module, "run_sweep", interrupted)
    with pytest.raises(SystemExit) as info:
        main(["sweep", "s.yaml", "--out", str(out), "--seeds", "4", "--set", "policy.k_est=10"])
    assert info.value.code == 130
    err = " ".join(capsys.readouterr().err.split())
    assert f"1 finished runs are kept in {out / RUNS_FILE}" in err
    expected = f"etsearch sweep s.yaml --out {out} --set policy.k_est=10 --seeds 4 --resume"
    assert expected in err


def test_resume_with_more_seeds_runs_only_the_new_ones(tmp_path: Path) -> None:
    path, out = write_small_sweep(tmp_path), tmp_path / "out"
    run_sweep(path, workers=1, out_dir=out, seeds=1, overrides=["policy.k_est=10"])
    calls: list[tuple[str, int, int]] = []
    more = run_sweep(path, workers=1, out_dir=out, seeds=2, overrides=["policy.k_est=10"],
                     resume=True, progress=lambda *a: calls.append(a))  # fmt: skip
    # 2 rows x 1 seed were kept; only the 2 runs of seed 1 ran (ticks 3 and 4 of 4).
    assert _run_ticks(calls) == [3, 4]
    assert [r["seed"] for r in more.to_dict()["runs"]] == [0, 1, 0, 1]
