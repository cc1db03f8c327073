import pytest

from locsafe_core.repro.budgets import (Budget, BudgetTable, UnknownBudgetError, current_budget,
                                        parse_budget)


@pytest.mark.parametrize("text, budget", [("smoke", Budget.SMOKE), ("ci", Budget.CI),
                                          (" PAPER ", Budget.PAPER), (Budget.CI, Budget.CI)])
def test_parse_valid(text, budget):
    assert parse_budget(text) is budget


def test_unknown_budget_names_value_and_valid_ones():
    with pytest.raises(UnknownBudgetError) as err:
        parse_budget("huge")
    msg = str(err.value)
    assert "'huge'" in msg and "smoke, ci, paper" in msg


def test_current_budget_reads_env(monkeypatch):
    monkeypatch.setenv("LOCSAFE_BUDGET", "paper")
    assert current_budget() is Budget.PAPER
    monkeypatch.delenv("LOCSAFE_BUDGET")
    assert current_budget() is Budget.CI
    monkeypatch.setenv("LOCSAFE_BUDGET", "full")
    with pytest.raises(UnknownBudgetError, match="LOCSAFE_BUDGET.*'full'"):
        current_budget()


def test_budget_order():
    assert Budget.SMOKE < Budget.CI < Budget.PAPER
    assert sorted([Budget.PAPER, Budget.SMOKE, Budget.CI]) == list(Budget)


def test_budget_table_requires_all_and_picks(monkeypatch):
    table = BudgetTable(smoke=1, ci=10, paper=100)
    assert table.pick("smoke") == 1 and table[Budget.PAPER] == 100
    monkeypatch.setenv("LOCSAFE_BUDGET", "ci")
    assert table.pick() == 10
    with pytest.raises(TypeError):
        BudgetTable(smoke=1, ci=2)  # type: ignore[call-arg]
    with pytest.raises(UnknownBudgetError):
        table["tiny"]
