"""``singletrack.batch`` as a package: the old import paths still work, and its errors speak
of the library's arguments, not of command-line options."""

import importlib

import numpy as np
import pytest

import singletrack
import singletrack.batch as batch
from singletrack.batch.table import TableError
from singletrack.cli import COMMAND_MODULES, main


def test_every_public_name_and_the_old_paths_import():
    for name in batch.__all__:
        assert getattr(batch, name) is not None
    assert singletrack.simulate_many is batch.simulate_many
    assert importlib.import_module("singletrack.batch_commands") is importlib.import_module(
        "singletrack.batch.commands"
    )
    assert "singletrack.batch.commands" in COMMAND_MODULES
    for part in ("kernels", "jobs", "run", "sweep", "table", "commands"):
        importlib.import_module(f"singletrack.batch.{part}")


def test_write_table_error_names_the_file_not_an_option(tmp_path):
    with pytest.raises(TableError, match=r"table file '.*x\.txt': must end in \.parquet or \.csv") as err:
        batch.write_table({"a": np.zeros(2)}, tmp_path / "x.txt")
    assert "--out" not in str(err.value)


def test_the_command_still_names_its_option(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "reverse"\n[grid]\n"body.mass_kg" = [1400]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "s.txt")]) == 2
    assert "--out" in capsys.readouterr().err
