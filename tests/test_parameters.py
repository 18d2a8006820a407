"""The parameter table (intrinsym.parameters) is the one source of the defaults, detect's documentation
and the command line's parameter flags."""

import pydoc

import intrinsym
from intrinsym.cli import build_parser
from intrinsym.parameters import BY_NAME, DEFAULTS, FLAG_PARAMETERS, KIND_DEFAULTS, PAPER, PARAMETERS


def test_the_table_has_every_parameter_once():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names)) == len(DEFAULTS)
    assert set(names) == set(DEFAULTS) == set(PAPER)
    assert all(DEFAULTS[n] == BY_NAME[n].default for n in names)
    # a default of None is the kind's: every kind gives every such value, and no other
    per_kind = {n for n in names if DEFAULTS[n] is None and n not in ("p_e", "p_t")}
    assert all(set(k) == per_kind for k in KIND_DEFAULTS.values())


def test_help_of_detect_documents_every_parameter():
    text = pydoc.render_doc(intrinsym.detect, renderer=pydoc.plaintext)
    assert "Other Parameters" in text
    for p in PARAMETERS:
        assert f"{p.name} : default " in text, p.name
        assert p.doc.split(" (")[0][:40] in " ".join(text.split()), p.name
    assert "per kind (region2d: 'signature' / mesh: 'sweep')" in text  # alpha_sampling's per-kind defaults


def test_command_line_flags_are_the_tables():
    parser = build_parser()
    detect = next(a for a in parser._subparsers._group_actions[0].choices.items() if a[0] == "detect")[1]
    group = next(g for g in detect._action_groups if g.title and g.title.startswith("parameters"))
    dests = {a.dest: a.option_strings for a in group._group_actions if a.dest != "paper"}
    assert set(dests) == set(FLAG_PARAMETERS)
    for name in FLAG_PARAMETERS:
        assert BY_NAME[name].flag in dests[name], (name, dests[name])

