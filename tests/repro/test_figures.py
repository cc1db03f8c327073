import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pytest

from locsafe_core.repro import UnknownIdError, save_figure, save_table, scoreboard
from locsafe_core.repro.figures import load_records, record_path


def _fig():
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    return fig


def test_save_figure_refuses_unknown_ids(isolated_outputs):
    with pytest.raises(UnknownIdError):
        save_figure("fig4.99", _fig())
    assert not (isolated_outputs / "generated").exists()


def test_save_figure_writes_files_record_and_stamp(isolated_outputs, monkeypatch):
    monkeypatch.setenv("LOCSAFE_BUDGET", "smoke")
    fig = _fig()
    png = save_figure("fig4.12", fig, numbers={"success_rate_after_3000_episodes": 0.75})
    assert png.name == "fig4.12.png" and png.stat().st_size > 0
    rec = json.loads(record_path("fig4.12").read_text())
    assert rec["budget"] == "smoke" and rec["title"] == "Figure 4.12"
    assert rec["numbers"] == {"success_rate_after_3000_episodes": 0.75}
    assert any("budget smoke" in t.get_text() for t in fig.texts)
    save_figure("fig4.12", fig, budget="ci")  # re-saving restamps, no second stamp
    assert [t.get_text() for t in fig.texts] == ["Figure 4.12 · locsafe · budget ci"]
    # diagrams also get an SVG
    save_figure("fig3.1", _fig())
    assert (isolated_outputs / "generated" / "figures" / "fig3.1.svg").is_file()


def test_nan_number_is_refused():
    with pytest.raises(ValueError, match="NaN"):
        save_figure("fig4.12", _fig(), numbers={"success_rate_after_3000_episodes": float("nan")})


def test_save_table_and_scoreboard_pairing():
    save_table("table4.1", [{"parameter": "learning_rate", "value": 0.00025}],
               budget="ci", numbers={"learning_rate": 0.00025, "discount": 0.98})
    rows = {r.id: r for r in scoreboard.build()}
    row = rows["table4.1"]
    assert row.produced and row.budget == "ci"
    nums = {n.key: n for n in row.numbers}
    assert nums["learning_rate"].difference == 0.0
    assert nums["discount"].difference == pytest.approx(-0.01)
    assert nums["replay_buffer"].reproduced is None and nums["replay_buffer"].thesis == 1000000
    assert nums["target_update"].difference is None  # a string: no difference
    assert not rows["fig5.6"].produced
    data = json.loads(scoreboard.to_json(list(rows.values())))
    assert data["summary"]["produced"] == 1
    item = next(i for i in data["items"] if i["id"] == "table4.1")
    assert {"produced", "notebook", "budget", "numbers"} <= set(item)
    assert "table4.1" in scoreboard.to_markdown(list(rows.values()))
    assert f"1/{len(rows)} figures and tables produced" in scoreboard.to_text(list(rows.values()))


def test_unreadable_record_is_reported_not_crashing(isolated_outputs):
    save_figure("fig4.2", _fig())
    record_path("fig4.2").write_text("{not json")
    assert "error" in load_records()["fig4.2"]
    row = next(r for r in scoreboard.build() if r.id == "fig4.2")
    assert not row.produced and "unreadable" in row.note
