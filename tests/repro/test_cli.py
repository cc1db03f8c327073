import json

import pytest

from locsafe_core.repro.cli import main


def test_list_and_scoreboard(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "fig4.12" in out and "chapters/ch3_prelims/01_agent_environment_loop.md" in out
    assert main(["scoreboard", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    fig412 = next(i for i in data["items"] if i["id"] == "fig4.12")
    assert fig412["produced"] is False
    assert fig412["numbers"][0] == {"key": "success_rate_after_3000_episodes", "thesis": 0.8,
                                    "reproduced": None, "difference": None,
                                    "direction": "higher", "verdict": "not yet produced", "reading_of": None}


def test_run_unknown_id_and_unproduced_id(capsys):
    assert main(["run", "fig4.99"]) == 2
    assert "not a registry id" in capsys.readouterr().err
    assert main(["run", "fig6.20", "--budget", "smoke"]) == 1
    assert "no notebook produces fig6.20" in capsys.readouterr().err


def test_bad_budget_is_rejected(capsys):
    with pytest.raises(SystemExit):
        main(["run", "fig3.1", "--budget", "huge"])
    assert "unknown budget 'huge'" in capsys.readouterr().err


def test_train_unknown_experiment(capsys):
    assert main(["train", "nope", "--budget", "smoke"]) == 2
    assert "unknown experiment 'nope'" in capsys.readouterr().err


@pytest.mark.notebooks
def test_run_regenerates_one_figure(isolated_outputs, capsys):
    assert main(["run", "fig3.1", "--budget", "smoke"]) == 0
    assert (isolated_outputs / "generated" / "figures" / "fig3.1.png").is_file()
    rec = json.loads((isolated_outputs / "generated" / "records" / "fig3.1.json").read_text())
    assert rec["budget"] == "smoke"


@pytest.mark.parametrize("setting, message", [
    ("no_such=1", "--set no_such: unknown config field; fields are"),
    ("total_steps=abc", "--set total_steps: expected int (like 2000), got 'abc'"),
    ("total_steps=2.5", "--set total_steps: expected int"),
    ("total_steps=NaN", "--set total_steps: NaN is not a finite number"),
    ("eval_episodes=-Infinity", "--set eval_episodes: -Infinity is not a finite number"),
    ("noequals", "--set expects KEY=VALUE, got 'noequals'"),
    ("=3", "--set expects KEY=VALUE, got '=3'"),
    ('seeds=[0, "x"]', "--set seeds[1]: expected int (like 0), got 'x'"),
    ("seeds=3", "--set seeds: expected tuple"),
    ('agent={"learning_rate": "fast"}', "--set agent.learning_rate: expected float"),
    ('agent={"nope": 1}', "--set agent: unknown field(s) ['nope']"),
    ("agent=1", "--set agent: a nested config takes a JSON object, got 1"),
    ("eval_every=-5", "must be a positive multiple of eval_every=-5"),  # the config's own check
])
def test_train_bad_override_is_one_line_and_status_2(capsys, setting, message):
    assert main(["train", "ch3-dqn-scratch", "--budget", "smoke", "--set", setting]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ch3-dqn-scratch: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_train_override_values_take_the_fields_type():
    from locsafe_core.experiments.ch3 import dqn as dqn_exp
    from locsafe_core.repro.cli import parse_overrides

    base = dqn_exp.DQN_SCRATCH.config("smoke")
    got = parse_overrides(["seeds=[3, 4]", 'agent={"learning_rate": 1, "hidden": [8]}', "env_id=CartPole-v1"],
                          base)
    assert got["seeds"] == (3, 4) and got["env_id"] == "CartPole-v1"
    assert got["agent"].learning_rate == 1.0 and isinstance(got["agent"].learning_rate, float)
    assert got["agent"].hidden == (8,) and got["agent"].gamma == base.agent.gamma


def test_a_reader_that_stops_early_is_not_an_error():
    # `python -m locsafe_core.repro scoreboard | head -1`: the pipe closes under us.
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "locsafe_core.repro", "scoreboard"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # before the command has printed anything
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0 and "Traceback" not in stderr, stderr
