"""Every singletrack error pickles with its message and fields intact (errors cross
process boundaries in batch runs), and simulate_many / sweep check every job before
dispatching, so a typo is one line from the main process, not a worker traceback."""

import importlib
import pickle
import pkgutil
from concurrent.futures import Executor, ProcessPoolExecutor

import pytest

import singletrack
from singletrack.batch import Job, simulate_many
from singletrack.errors import ParameterError, ScenarioError, SingletrackError


def _all_error_classes():
    for mod in pkgutil.walk_packages(singletrack.__path__, "singletrack."):
        try:
            importlib.import_module(mod.name)
        except ImportError:
            continue
    seen, todo = [], [SingletrackError]
    while todo:
        cls = todo.pop()
        seen.append(cls)
        todo.extend(cls.__subclasses__())
    return seen


def _instance(cls):
    if issubclass(cls, ParameterError):
        return cls(["body.mass_kg = -3: allowed (0, 1e5]", "vehicle: unknown key 'x'"])
    return cls("field = 1.5: allowed [0, 1]")


@pytest.mark.parametrize("cls", _all_error_classes(), ids=lambda c: c.__name__)
def test_every_error_pickles_with_message_and_fields(cls):
    exc = _instance(cls)
    exc.extra_field = {"key": "value"}
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls
    assert str(back) == str(exc) and back.args == exc.args
    assert back.__dict__ == exc.__dict__


def test_parameter_error_keeps_its_problem_list():
    exc = ParameterError(["a = 1: bad", "b = 2: bad"])
    back = pickle.loads(pickle.dumps(exc))
    assert back.problems == ["a = 1: bad", "b = 2: bad"] and str(back) == "2 problems: a = 1: bad; b = 2: bad"


def _raise_parameter_error():
    raise ParameterError(["vehicle.toml: body.mass_kg = -1: allowed (0, 10000]"])


def test_error_raised_in_a_worker_process_arrives_intact():
    import multiprocessing

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        with pytest.raises(ParameterError) as err:
            pool.submit(_raise_parameter_error).result()
    assert str(err.value) == "vehicle.toml: body.mass_kg = -1: allowed (0, 10000]"
    assert err.value.problems == ["vehicle.toml: body.mass_kg = -1: allowed (0, 10000]"]


class CountingExecutor(Executor):
    def __init__(self):
        self.submitted = 0

    def submit(self, fn, *args, **kwargs):  # pragma: no cover - must not be reached
        self.submitted += 1
        raise AssertionError("dispatched a job list with a bad job")


@pytest.mark.parametrize(
    "bad,needle",
    [
        (Job("no_such_scenario"), "no_such_scenario"),
        (Job("test1", vehicle="no_such_car"), "no_such_car"),
        (Job("test1", overrides={"body.mass_kgg": 1400.0}), "mass_kgg"),
        (Job("test1", overrides={"body.mass_kg": -5.0}), "body.mass_kg"),
        (Job("test1", dt=1.0), "dt"),
        (Job("test1", variant="thesys"), "thesys"),
    ],
)
def test_simulate_many_checks_every_job_before_dispatching(bad, needle):
    pool = CountingExecutor()
    jobs = [Job("test1"), Job("reverse"), bad]
    with pytest.raises(SingletrackError, match=needle) as err:
        simulate_many(jobs, pool, traces=False)
    assert pool.submitted == 0 and "\n" not in str(err.value)


def test_sweep_with_a_typo_is_one_line_before_any_worker(tmp_path, capsys):
    from singletrack.cli import main

    p = tmp_path / "s.toml"
    p.write_text('scenario = "test1"\nvehicle = "no_such_car"\n[grid]\n"body.mass_kg" = [1300.0, 1400.0]\n')
    assert main(["sweep", str(p), "--out", str(tmp_path / "t.csv"), "--workers", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_car" in err[0]


def test_scenario_error_is_still_a_value_error():
    assert issubclass(ScenarioError, ValueError)
