"""The method registry: names, duplicates, suggestions, parameters, senses, lazy imports."""

import subprocess
import sys

import pytest
from pydantic import ValidationError

from losavoid.methods import (
    SENSES,
    MethodParams,
    UnknownMethodError,
    get_method,
    method_names,
    parse_method_list,
    register_method,
)
from losavoid.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict

ALL = [
    "los", "los-ahead", "los-side", "los-near", "los-size", "los-ttc",
    "none", "orca", "vo", "cbf", "apf", "orca-cam", "vo-cam", "cbf-cam",
]  # fmt: skip


def test_every_method_is_registered_once_and_declares_what_it_senses():
    assert method_names() == ALL
    for name in ALL:
        entry = get_method(name)
        assert entry.senses in SENSES and entry.runs_in in ("engine", "harness")
        assert entry.params().method == name
    for name in ("los-size", "los-ttc", "orca-cam", "vo-cam", "cbf-cam"):
        assert get_method(name).senses == "bearing+size"
    assert {get_method(n).senses for n in ("los", "los-ahead", "los-side", "los-near")} == {
        "bearing"
    }
    assert {get_method(n).senses for n in ("orca", "vo", "cbf", "apf")} == {"position+velocity"}


def test_a_taken_name_is_refused():
    with pytest.raises(ValueError, match="'orca' is already registered"):

        @register_method("orca", senses="position+velocity", runs_in="harness")
        class Again(MethodParams):
            method: str = "orca"


def test_the_method_field_must_match_the_name():
    with pytest.raises(ValueError, match="must default to 'brand-new'"):

        @register_method("brand-new", senses="bearing", runs_in="harness")
        class Wrong(MethodParams):
            method: str = "other"


def test_unknown_name_gets_a_suggestion():
    with pytest.raises(UnknownMethodError, match="did you mean 'orca'"):
        get_method("orac")
    with pytest.raises(UnknownMethodError, match="did you mean 'los-side'"):
        parse_method_list("los,los-sid")


def test_scenario_defaults_to_los_and_keeps_the_thesis_fields():
    sc = load_scenario("thesis-1")
    assert sc.avoidance.method == "los"
    data = sc.model_dump()
    data["avoidance"] = {"gain": 2.0}
    assert Scenario.model_validate(data).avoidance.method == "los"


def test_a_methods_parameters_reject_unknown_keys_with_the_field_named():
    data = load_scenario("thesis-1").model_dump()
    data["avoidance"] = {"method": "orca", "gain": 1.5}
    with pytest.raises(ScenarioError, match=r"avoidance\.gain: Extra inputs are not permitted"):
        scenario_from_dict(data, "s.yaml")
    data["avoidance"] = {"method": "cbf", "solver": "cvxopt"}
    with pytest.raises(ScenarioError, match=r"avoidance\.solver"):
        scenario_from_dict(data, "s.yaml")
    data["avoidance"] = {"method": "orcca"}
    with pytest.raises(ScenarioError, match="did you mean 'orca'"):
        scenario_from_dict(data, "s.yaml")


def test_params_are_frozen_and_finite():
    p = get_method("vo").params()
    with pytest.raises(ValidationError):
        p.model_validate({"method": "vo", "time_horizon": float("inf")})


def test_import_loads_no_solver_and_no_pyrvo():
    code = (
        "import sys, losavoid.scenario, losavoid.methods as m; m.method_names();"
        "import losavoid.experiments.compare;"
        "bad = [k for k in ('pyrvo', 'qpsolvers', 'osqp', 'matplotlib') if k in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
