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
                                    "reproduced": None, "difference": None}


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
