"""The parameter table (intrinsym.parameters) is the one source of the defaults, detect's documentation
and the command line's parameter flags."""

import pydoc
import re

import intrinsym
from intrinsym.cli import build_parser
import pickle

import pytest
from hypothesis import given, strategies as st

from intrinsym import InputError
from intrinsym.parameters import (AUTO, BY_NAME, DEFAULTS, FLAG_PARAMETERS, KIND_DEFAULTS, PAPER, PARAMETERS,
                                  Parameters, PerSample, resolve_parameters)


def test_the_table_has_every_parameter_once():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names)) == len(DEFAULTS)
    assert set(names) == set(DEFAULTS) == set(PAPER)
    assert all(DEFAULTS[n] == BY_NAME[n].default for n in names)
    # a default of "auto" is the kind's: every kind gives every such value, and no other
    per_kind = {n for n in names if DEFAULTS[n] == AUTO}
    assert per_kind >= {"p_e", "p_t", "alpha_sampling"}
    assert all(set(k) == per_kind for k in KIND_DEFAULTS.values())
    # each default, each kind's value and each of the paper's passes its own check; no None marker is left
    for name in names:
        assert all(BY_NAME[name].accepts.ok(v[name]) for v in (DEFAULTS, PAPER, *KIND_DEFAULTS.values()) if name in v)
    assert [n for n in names if DEFAULTS[n] is None] == []


def test_help_of_detect_documents_every_parameter():
    text = pydoc.render_doc(intrinsym.detect, renderer=pydoc.plaintext)
    assert "Other Parameters" in text
    for p in PARAMETERS:
        assert f"{p.name} : default " in text, p.name
        assert p.doc.split(" (")[0][:40] in " ".join(text.split()), p.name
    assert "per kind (region2d: 'signature' / mesh: 'sweep')" in text  # alpha_sampling's per-kind defaults


def _detect_parser():
    return build_parser()._subparsers._group_actions[0].choices["detect"]


def test_command_line_flags_are_the_tables():
    group = next(g for g in _detect_parser()._action_groups if g.title and g.title.startswith("parameters"))
    dests = {a.dest: a.option_strings for a in group._group_actions if a.dest != "paper"}
    assert sorted(FLAG_PARAMETERS) == sorted(set(FLAG_PARAMETERS)) == sorted(p.name for p in PARAMETERS if p.flag)
    assert set(dests) == set(FLAG_PARAMETERS)
    for name in FLAG_PARAMETERS:
        assert BY_NAME[name].flag in dests[name], (name, dests[name])
        assert BY_NAME[name].help, name


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def test_detect_help_shows_every_flag_with_its_default(monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # each flag's help on one line: no wrapping at hyphens
    lines = _detect_parser().format_help().splitlines()
    for name in FLAG_PARAMETERS:
        p = BY_NAME[name]
        start = next(i for i, line in enumerate(lines) if line.split()[:1] == [p.flag])
        end = next(i for i in range(start + 1, len(lines)) if not lines[i].startswith(" " * 4))
        text = " ".join(" ".join(lines[start:end]).split())
        if p.type is bool:  # a switch: the flag says what it turns off
            assert p.default is True and p.flag.startswith("--no-"), name
        elif p.default != AUTO:
            assert re.search(rf"\(default {re.escape(str(p.default))}[);]", text), (name, text)
        else:  # the kind's: each kind's value, or the one they share
            values = [_shown(v[name]) for v in KIND_DEFAULTS.values()]
            kinds = values[0] if len(set(values)) == 1 else ", ".join(
                f"{v} in {dim}" for v, dim in zip(values, ("2D", "3D")))
            assert f"(default auto: {kinds}" in text, (name, text)


def _examples(p):
    """(the flag and its value, the value it sets) for examples of parameter p's flag."""
    if p.type is bool:
        return [([p.flag], not p.default)]
    auto = [([p.flag, "auto"], AUTO)] if p.default == AUTO else []
    if p.choices:
        return [([p.flag, c], c) for c in p.choices] + auto
    if p.type is PerSample:
        return [([p.flag, "0.002"], 0.002), ([p.flag, "3n"], PerSample(3.0)), ([p.flag, "0.5n"], PerSample(0.5))] + auto
    return [([p.flag, "7"], p.type(7))] + ([([p.flag, "0.25"], 0.25)] if p.type is float else []) + auto


def test_each_flag_sets_its_parameter():
    parser = build_parser()
    head = ["detect", "shape.png", "--out", "out"]
    assert not set(FLAG_PARAMETERS) & set(vars(parser.parse_args(head)))  # not given: the default (or --paper's)
    for name in FLAG_PARAMETERS:
        for argv, value in _examples(BY_NAME[name]):
            got = getattr(parser.parse_args(head + argv), name)
            assert got == value and type(got) is type(value), (argv, got)


def test_a_pairs_flag_that_is_neither_a_fraction_nor_per_sample_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["detect", "shape.png", "--out", "out", "--p-t", "threen"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "expected auto, a fraction or kn (k pairs per sample), got 'threen'" in err


def test_parameters_are_one_frozen_checked_mapping():
    p = resolve_parameters("mesh", n_samples=3000)
    assert isinstance(p, Parameters) and p.kind == "mesh" and p.n_samples == 3000
    assert list(p) == list(DEFAULTS) and p.eps_d == p["eps_d"] == DEFAULTS["eps_d"]
    with pytest.raises(AttributeError):
        p.kind = "region2d"
    with pytest.raises(TypeError):
        p["eps_d"] = 0.1
    with pytest.raises(AttributeError, match="no parameter 'epsilon'"):
        p.epsilon
    assert pickle.loads(pickle.dumps(p)) == p == dict(p)  # a Dask task can carry it
    q = p.replace(sigma_b=0.3)
    assert q.sigma_b == 0.3 and p.sigma_b == DEFAULTS["sigma_b"] and q.p_t == p.p_t
    with pytest.raises(InputError, match="sigma_b must be a positive number, got -1"):
        p.replace(sigma_b=-1)
    for bad in (-1, 2.5, True):  # the halves' detection bound (compact.py step 4b) counts samples
        with pytest.raises(InputError, match=f"redetect_max must be a non-negative integer, got {bad}"):
            p.replace(redetect_max=bad)
    assert p.replace(redetect_max=0).redetect_max == 0


def test_auto_pairs_become_the_fraction_the_per_sample_count_gives():
    # the detector's stop and keep thresholds, as it computed them before "auto" (bit for bit)
    for kind, pairs in (("region2d", 4.0), ("mesh", 3.0)):
        for n in (2, 50, 500, 3000):
            N = n * (n - 1) / 2
            p = resolve_parameters(kind, n_samples=n)
            assert p.p_t == min(1.0, pairs * n / N) and p.p_e == min(1.0, 0.025 * n / N)
            assert resolve_parameters(kind, n_samples=n, p_t=PerSample(pairs)) == p
    # without n they stay per sample; a fraction given stays as given
    assert resolve_parameters("mesh").p_t == PerSample(3.0)
    assert resolve_parameters("mesh", n_samples=3000, p_t=0.001).p_t == 0.001


@given(pairs=st.floats(1e-3, 1e3), n=st.integers(2, 20000))
def test_per_sample_is_that_many_pairs_per_sample(pairs, n):
    f = PerSample(pairs).fraction(n)
    N = n * (n - 1) / 2
    assert 0 < f <= 1
    assert f == 1.0 or abs(f * N - pairs * n) <= 1e-9 * pairs * n


@pytest.mark.parametrize("kw, message", [
    ({"alpha_sampling": None}, "alpha_sampling must be 'uniform', 'width-stratified', 'signature', 'sweep' or "
                               "'auto', got None"),
    ({"ssm_max_pairs": 2.5}, "ssm_max_pairs must be 'auto' or a non-negative integer, got 2.5"),
    ({"p_e": 0}, "p_e must be a fraction in (0, 1], 'auto' or pairs per sample"),
    ({"eps_d": "auto"}, "eps_d must be a positive number, got 'auto'"),
    ({"fresh_alpha": 1}, "fresh_alpha must be True or False, got 1"),
    ({"beta_radius": (2.0,)}, "beta_radius must be None (anywhere) or two distances"),
])
def test_each_value_out_of_its_range_says_what_it_takes(kw, message):
    with pytest.raises(InputError) as e:
        resolve_parameters("region2d", **kw)
    assert str(e.value).startswith(message), str(e.value)


def test_vote_defaults_are_the_papers_reading():
    import inspect

    from intrinsym.voting import vote

    defaults = {k: v.default for k, v in inspect.signature(vote).parameters.items()
                if v.default is not inspect.Parameter.empty}
    same_name = {"eps_d", "p_e", "p_t", "tol", "max_rounds", "alpha_sampling", "fresh_alpha", "beta_radius",
                 "as_map", "map_agreement"}
    assert {k: defaults[k] for k in same_name} == {k: PAPER[k] for k in same_name}
    assert defaults["scheme"] == PAPER["voting_scheme"]
    assert defaults["min_width"] == 0.0  # the paper has no near-identity guard
