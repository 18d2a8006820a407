"""The detector's parameters: one table, from which the defaults, their checks, :func:`detect`'s
documentation and the command line's flags follow, and the frozen :class:`Parameters` a run uses.

Each :class:`Parameter` says what it is in a line, the stage that reads it, its default, the values it
takes (:class:`Check`, one message for each) and the command-line flag that sets it, if any: what
the flag takes and its line in ``--help`` (:func:`flag_help`). A default of ``"auto"`` means the
shape's kind decides (:data:`KIND_DEFAULTS`); for ``p_e`` and ``p_t`` the kind gives a number of pairs
per sample (:class:`PerSample`), made a fraction of the ``N = n(n - 1)/2`` pairs once ``n`` is known.
:data:`PAPER` is the paper's literal reading. Why each default is what it is, with the measurements,
is in docs/decisions.md ("The defaults and their measurements" and the sections it points to);
lengths are in sample spacings ``h`` where the line says so, else relative to ``L_X``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field

from .errors import InputError

#: The value of a parameter whose default the shape's kind gives.
AUTO = "auto"


@dataclass(frozen=True)
class PerSample:
    """``pairs`` pairs per sample: with ``n`` samples, ``pairs * n`` of the ``N = n(n - 1)/2`` pairs.

    The form in which the kinds give ``p_e`` and ``p_t`` (a fraction of N would keep a
    different share of the pairs at each number of samples); ``detect(shape, p_t=PerSample(2.0))``
    or ``--p-t 2n`` asks for it.
    """

    pairs: float

    def fraction(self, n: int) -> float:
        """This many pairs as a fraction of the N pairs of ``n`` samples (at most 1)."""
        N = n * (n - 1) / 2
        return min(1.0, self.pairs * n / N) if N else 1.0

    def __str__(self) -> str:
        return f"{self.pairs:g}n"


@dataclass(frozen=True)
class Check:
    """The values a parameter takes: ``ok(value)``, and what they are in an error message."""

    ok: Callable[[object], bool]
    what: str


def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _integral(v) -> bool:
    return _real(v) and int(v) == v


def _one_of(*choices: str) -> Check:
    shown = [repr(c) for c in choices]
    return Check(lambda v: isinstance(v, str) and v in choices,
                 " or ".join(shown) if len(shown) < 3 else ", ".join(shown[:-1]) + " or " + shown[-1])


POSITIVE = Check(lambda v: _real(v) and v > 0, "a positive number")
NON_NEGATIVE = Check(lambda v: _real(v) and v >= 0, "0 or a positive number")
FRACTION = Check(lambda v: _real(v) and 0 < v <= 1, "a fraction in (0, 1]")
CLOSED_FRACTION = Check(lambda v: _real(v) and 0 <= v <= 1, "a fraction in [0, 1]")
OPEN_FRACTION = Check(lambda v: _real(v) and 0 < v < 1, "a fraction in (0, 1)")
SHARE = Check(lambda v: _real(v) and 0 <= v < 1, "in [0, 1)")
COUNT = Check(lambda v: _integral(v) and v >= 1, "a positive integer")
COUNT_OR_ZERO = Check(lambda v: _integral(v) and v >= 0, "a non-negative integer")
RATIO = Check(lambda v: _real(v) and v >= 1, "a number >= 1")
SWITCH = Check(lambda v: isinstance(v, bool), "True or False")
PAIRS = Check(lambda v: v == AUTO or (_real(v) and 0 < v <= 1) or (isinstance(v, PerSample) and _real(v.pairs)
                                                                   and v.pairs > 0),
              "a fraction in (0, 1], 'auto' or pairs per sample (PerSample(k); on the command line kn)")
RADII = Check(lambda v: v is None or (isinstance(v, (tuple, list)) and len(v) == 2 and all(map(_real, v))
                                      and 0 <= v[0] < v[1]),
              "None (anywhere) or two distances (lo, hi) in h with 0 <= lo < hi")


@dataclass(frozen=True)
class Parameter:
    """One parameter of :func:`intrinsym.detect`."""

    name: str
    default: object
    stage: str
    doc: str
    flag: str | None = None  # the command-line flag that sets it (its name then in FLAG_PARAMETERS)
    type: type | None = None  # what the flag takes: float, int, bool (a switch to not the default), PerSample; None: str
    choices: tuple = ()  # the values the flag takes, if only some
    help: str = ""  # the flag's --help text; {default} is the default, {paper} the paper's, {<name>} name's
    check: Check | None = None  # the values it takes (None: one of choices)

    @property
    def accepts(self) -> Check:
        """The check of a value (``"auto"`` passes too where the kind gives the default)."""
        auto = self.default == AUTO
        if self.check is None:
            return _one_of(*self.choices, *((AUTO,) if auto else ()))
        if not auto or self.check is PAIRS:
            return self.check
        return Check(lambda v: v == AUTO or self.check.ok(v), f"'auto' or {self.check.what}")


PARAMETERS = (
    # voting (Sec. 4)
    Parameter("eps_d", 0.03, "voting", "relative tolerance of each equality of criterion (1) (paper 0.03)",
              "--eps-d",
              type=float, help="criterion (1) tolerance (default {default})", check=POSITIVE),
    Parameter("tol", 0.5, "voting", "absolute floor of criterion (1)'s tolerance, in h (paper 0: the short pairs "
              "of a figure's own symmetry never pass)", "--tol",
              type=float, help="absolute tolerance floor of (1), in sample spacings (default {default})",
              check=NON_NEGATIVE),
    Parameter("p_e", AUTO, "voting", "keep a voted set of more than p_e N pairs, N = n(n - 1)/2 (paper 0.003%); "
              "auto: per sample", "--p-e",
              type=PerSample, help="keep a voted set above p_e*N pairs: a fraction, or kn for k pairs per sample "
              "(default {default})", check=PAIRS),
    Parameter("p_t", AUTO, "voting", "stop voting at p_t N symmetric pairs (paper 0.06-0.1%); auto: per sample",
              "--p-t",
              type=PerSample, help="stop voting at p_t*N pairs: a fraction, or kn for k pairs per sample "
              "(default {default})", check=PAIRS),
    Parameter("min_width", 3.0, "voting", "near-identity guard: pairs narrower than this, in h, are not voted on "
              "(not in the paper)", "--min-width",
              type=float, help="near-identity guard, in sample spacings (default {default})", check=NON_NEGATIVE),
    Parameter("voting_scheme", "two-pair", "voting", "'two-pair' (paper) or 'one-pair' (its Fig. 6c)",
              "--voting-scheme",
              choices=("two-pair", "one-pair"), help="vote for two pairs, as the paper, or for one, as its Fig. 6c, "
              "for comparison (default {default})"),
    Parameter("alpha_sampling", AUTO, "voting", "how alpha is drawn: 'uniform' (paper), 'width-stratified', "
              "'signature', 'sweep'", "--alpha-sampling",
              choices=("uniform", "width-stratified", "signature", "sweep"),
              help="how voting draws alpha (default {default}; uniform: the paper's)"),
    Parameter("fresh_alpha", True, "voting", "draw alpha among pairs not yet in Phi (paper: any)", check=SWITCH),
    Parameter("beta_radius", (2.0, 6.0), "voting", "draw beta within this range of distances from alpha, in h "
              "(None: anywhere, as the paper)", check=RADII),
    Parameter("as_map", True, "voting", "reduce each voted set to its consistent one-to-one core (not in the paper)",
              check=SWITCH),
    Parameter("map_agreement", 0.9, "voting", "share of the others each pair of that core agrees with",
              check=FRACTION),
    # scales (Sec. 5)
    Parameter("n_bins", 10, "scales", "IDP bins l (paper 10)", "--bins",
              type=int, help="IDP bins l (default {default})", check=COUNT),
    Parameter("profile", "idp", "scales", "the pair signature the SSM compares: 'idp' (paper), 'mean-width', "
              "'width'", "--profile",
              choices=("idp", "mean-width", "width"), help="the pair signature the scales compare: the IDP, as the "
              "paper, or Sec. 5's simpler alternatives, the supporting pairs' mean width or the pair's own width "
              "(default {default})"),
    Parameter("sigma_b", 0.5, "scales", "IDP weight width, relative to L_X (paper 0.2)", "--sigma-b",
              type=float, help="IDP weight width (default {default})", check=POSITIVE),
    Parameter("ssm_affinity", "local-sets", "scales", "SSM kernel width: 'local' (ZP local scaling, paper), "
              "'local-sets' (outside each pair's own voted set), 'global'", "--ssm-affinity",
              choices=("local", "local-sets", "global"), help="SSM kernel width: ZP local scaling, local scaling "
              "outside each pair's own voted set, or one global width (default {default})"),
    Parameter("ssm_neighbours", 7, "scales", "neighbour rank K of the local scaling (ZP 7)", check=COUNT),
    Parameter("ssm_max_pairs", AUTO, "scales", "SSM over at most this many pairs, the rest by nearest profile; "
              "0: all (paper)", "--ssm-max-pairs",
              type=int, help="SSM over at most this many pairs, the rest by nearest profile, 0 = all "
              "(default {default})", check=COUNT_OR_ZERO),
    Parameter("sigma_b_local", AUTO, "scales", "a second IDP width whose scales are returned too; 0: off",
              "--sigma-b-local",
              type=float, help="a second IDP width whose scales are returned too, 0 = off (default {default})",
              check=Check(NON_NEGATIVE.ok, "0 (off) or a positive number")),
    # symmetries (Sec. 6)
    Parameter("scm_sigma", 0.1, "symmetries", "SCM kernel width (paper 0.01)", "--scm-sigma",
              type=float, help="SCM kernel width (default {default})", check=POSITIVE),
    Parameter("scm_coverage", 0.3, "symmetries", "a representative enters a scale's SCM when more than this "
              "share of its set lies in the scale cluster (paper 0.9)", "--scm-coverage",
              type=float, help="share of a voted set inside a scale for its representative to count "
              "(default {default}; paper {paper})", check=FRACTION),
    Parameter("scm_knn", 12, "symmetries", "Euclidean neighbours whose translation bound is computed", check=COUNT),
    Parameter("scm_smax_samples", 0, "symmetries", "far pairs whose bound enters S_max (0: neighbours only)",
              check=COUNT_OR_ZERO),
    Parameter("translation_bound", True, "symmetries", "the SCM's translation upper bound D_t (paper)",
              "--no-translation-bound",
              type=bool, help="SCM without the translation upper bound", check=SWITCH),
    Parameter("void_fraction", 0.1, "symmetries", "a domain covering less than this share of the cluster's "
              "points is void (paper 0.1)", check=FRACTION),
    # the table's order is result.json's: these two scale parameters, and max_rounds, as they always stood
    Parameter("k_max_scales", 10, "scales", "scale clusters at most", check=COUNT),
    Parameter("scale_min_share", AUTO, "scales", "set scale clusters under this share of the pairs aside and "
              "cluster the rest again; 0: off", "--scale-min-share",
              type=float, help="set scale clusters below this share of the pairs aside and cluster the rest again, "
              "0 = off (default {default})", check=SHARE),
    Parameter("symmetry_split_quality", 0.99, "symmetries", "rotation quality a scale's best split needs to "
              "become several symmetries (0: always, as ZP)", "--split-quality",
              type=float, help="rotation quality needed to split a scale into several symmetries "
              "(default {default}; 0: always split, as ZP)", check=Check(CLOSED_FRACTION.ok, "in [0, 1]")),
    Parameter("symmetry_split_levels", 3, "symmetries", "levels of that split (1: one, as ZP)", "--split-levels",
              type=int, help="levels of that split: each symmetry found is tried again on its own "
              "(default {default}; 1: one split, as ZP)", check=COUNT),
    Parameter("k_max_symmetries", 10, "symmetries", "symmetries per scale at most", check=COUNT),
    # self-maps (beyond the paper, Sec. 8)
    Parameter("self_maps", True, "maps", "a self-map for each non-void symmetry", check=SWITCH),
    Parameter("map_anchors", 32, "maps", "anchor correspondences a map's extension is checked against",
              check=COUNT),
    Parameter("max_maps", 4, "maps", "maps per symmetry at most", check=COUNT),
    Parameter("map_min_coverage", 0.2, "maps", "share of its domain a map must reach with confidence",
              check=CLOSED_FRACTION),
    Parameter("map_reach", "shape", "maps", "'shape': each map also beyond its domain where it stays "
              "consistent; 'domain': not", choices=("shape", "domain")),
    Parameter("map_refine_radius", 6.0, "maps", "each reported map's correspondences move to the image within "
              "this many h that best keeps their distances to the anchors (0: off)",
              check=NON_NEGATIVE),
    Parameter("map_refine_anchors", 128, "maps", "anchors of that refinement", check=COUNT),
    Parameter("map_zoomout", 0, "maps", "an option under measurement: maps of the whole shape are also tried "
              "by ZoomOut to this many functions of the samples' heat-kernel basis before that refinement, "
              "and kept when they keep distances as well (0: off)", check=COUNT_OR_ZERO),
    # the compact result (beyond the paper)
    Parameter("compact", True, "compact", "report every level once, from the maps (False: the raw scales, as "
              "the paper)", check=SWITCH),
    Parameter("map_max_distortion", 0.03, "compact", "a map is kept when its 90th-percentile distortion is "
              "within this share of L_X", check=POSITIVE),
    Parameter("map_max_involution", 0.03, "compact", "... and its involution error within this share of L_X",
              check=POSITIVE),
    Parameter("repeat_iou", 0.8, "compact", "two symmetries with agreeing maps and domains this alike are one",
              check=FRACTION),
    Parameter("level_ratio", 1.3, "compact", "scales within this ratio of each other's widths are one level",
              check=RATIO),
    Parameter("domain_near", 4.0, "compact", "a domain is where its maps hold, within this many h of its "
              "cluster", check=POSITIVE),
    Parameter("redetect_max", 250, "compact", "detect again on each half of the largest symmetry's map that "
              "smaller symmetries hold under half of, on at most this many of its samples (spread by farthest "
              "point; what it finds is extended to the rest) (0: never)", check=COUNT_OR_ZERO),
    Parameter("own_map_margin", AUTO, "compact", "each part's first map is searched again on the part's own "
              "distances and replaced when the new one keeps them better, its mean distortion below this "
              "times the old one's; the part's other near-isometries found there join its maps (0: off; "
              "auto: 0.85 in 2D, off in 3D)", check=NON_NEGATIVE),
    # the segmentation enhancement (Sec. 7)
    Parameter("enhance", True, "segmentation", "snap the whole shape's labels to a minima-rule "
              "over-segmentation (raw labels kept)", "--no-enhance",
              type=bool, help="labels of the whole shape without the segmentation enhancement (Sec. 7): only the raw "
              "ones in result.npz, the figures and the PLY meshes", check=SWITCH),
    Parameter("minima_radius", 0.02, "segmentation", "curvature (meshes) or contour smoothing (regions) over "
              "this times sqrt(area)", check=POSITIVE),
    Parameter("minima_depth", 0.7, "segmentation", "meshes: a crease where the concavity passes this",
              check=POSITIVE),
    Parameter("minima_min_area", 0.002, "segmentation", "meshes: segments of at least this share of the area",
              check=OPEN_FRACTION),
    Parameter("contour_depth", 0.1, "segmentation", "regions: cuts at concave points deeper than this",
              check=POSITIVE),
    Parameter("contour_min_area", 0.01, "segmentation", "regions: segments of at least this share of the area",
              check=OPEN_FRACTION),
    Parameter("snap_reach", 3.0, "segmentation", "a symmetry's boundary moves onto a segment's edge within this "
              "many h", "--snap-reach",
              type=float, help="segmentation enhancement: how far (sample spacings) a symmetry's boundary may move "
              "onto a minima-rule segment's (default {default})", check=POSITIVE),
    Parameter("max_rounds", 20000, "voting", "voting rounds at most", check=COUNT),
)

BY_NAME = {p.name: p for p in PARAMETERS}

#: Every parameter's default (``"auto"``: the shape's kind decides, :data:`KIND_DEFAULTS`).
DEFAULTS = {p.name: p.default for p in PARAMETERS}  # in the table's order (result.json lists them so)

#: The values of the ``"auto"`` defaults, by kind of shape (docs/decisions.md, "Per kind").
KIND_DEFAULTS = {
    "region2d": dict(p_e=PerSample(0.025), p_t=PerSample(4.0), alpha_sampling="signature", ssm_max_pairs=0,
                     sigma_b_local=0.0, scale_min_share=0.0, own_map_margin=0.85),
    "mesh": dict(p_e=PerSample(0.025), p_t=PerSample(3.0), alpha_sampling="sweep", ssm_max_pairs=2000,
                 sigma_b_local=0.2, scale_min_share=0.05, own_map_margin=0.0),
}

#: The paper's literal reading, for comparison: ``detect(shape, **PAPER)``
#: (the same for every kind of shape).
PAPER = dict(DEFAULTS, tol=0.0, p_e=0.00003, p_t=0.001, alpha_sampling="uniform",
             fresh_alpha=False, beta_radius=None, as_map=False, sigma_b=0.2, ssm_affinity="local",
             ssm_max_pairs=0, sigma_b_local=0.0, scale_min_share=0.0, scm_sigma=0.01, scm_coverage=0.9,
             symmetry_split_quality=0.0, symmetry_split_levels=1, compact=False, own_map_margin=0.0)

#: The parameters the command line sets, each by its flag, in the order ``--help`` lists them (by stage).
FLAG_PARAMETERS = ("eps_d", "p_e", "p_t", "alpha_sampling", "voting_scheme", "min_width", "tol",
                   "n_bins", "sigma_b", "profile", "sigma_b_local", "ssm_max_pairs", "scale_min_share", "ssm_affinity",
                   "scm_sigma", "scm_coverage", "symmetry_split_quality", "symmetry_split_levels", "translation_bound",
                   "enhance", "snap_reach")

#: How ``--help`` names the kinds of shape.
_KIND_NAMES = {"region2d": "2D", "mesh": "3D"}


@dataclass(frozen=True, eq=False)
class Parameters(Mapping):
    """The parameters of one run, resolved for a kind of shape and checked: read-only.

    A mapping (``p["eps_d"]``, ``dict(p)``, ``detect(shape, **p)``; equal to a dict of the same
    values) and attributes (``p.eps_d``).
    Made by :func:`resolve_parameters`; with ``n_samples`` known, ``p_e`` and ``p_t`` are fractions.
    """

    kind: str
    entries: dict = field(repr=False)
    n_samples: int | None = None

    def __getitem__(self, name: str):
        return self.entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def __getattr__(self, name: str):
        entries = self.__dict__.get("entries")
        if entries is not None and name in entries:
            return entries[name]
        raise AttributeError(f"{type(self).__name__!r} has no parameter {name!r}")

    def replace(self, **changes) -> Parameters:
        """These parameters with some changed, resolved and checked again."""
        return resolve_parameters(self.kind, n_samples=self.n_samples, **{**self.entries, **changes})


def resolve_parameters(kind: str, n_samples: int | None = None, **parameters) -> Parameters:
    """The parameters :func:`intrinsym.detect` runs with on a shape of this kind, checked.

    :data:`DEFAULTS`, then ``parameters``, each ``"auto"`` replaced by the kind's
    :data:`KIND_DEFAULTS`; with ``n_samples``, ``p_e`` and ``p_t`` given per sample become fractions of
    the ``n(n - 1)/2`` pairs. An unknown name, a kind with no defaults or a value out of its range is an
    :class:`InputError` naming it, what it takes and what came.
    """
    unknown = sorted(set(parameters) - set(DEFAULTS))
    if unknown:
        raise InputError(f"unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(DEFAULTS)}")
    if kind not in KIND_DEFAULTS:
        raise InputError(f"unknown shape kind {kind!r}; expected one of {', '.join(map(repr, KIND_DEFAULTS))}")
    p = {**DEFAULTS, **parameters}
    for name, value in p.items():
        accepts = BY_NAME[name].accepts
        if not accepts.ok(value):
            raise InputError(f"{name} must be {accepts.what}, got {value!r}")
        if value == AUTO:
            p[name] = KIND_DEFAULTS[kind][name]
    if p["compact"] and not p["self_maps"]:
        raise InputError("compact=True needs self_maps=True (the compact result is built from the maps)")
    if isinstance(n_samples, numbers.Integral) and n_samples >= 2:  # else the sampler says what is wrong
        for name in ("p_e", "p_t"):
            if isinstance(p[name], PerSample):
                p[name] = p[name].fraction(n_samples)
    return Parameters(kind, p, n_samples)


def flag_help(name: str) -> str:
    """The ``--help`` text of a parameter's flag: its :attr:`Parameter.help` with ``{default}`` the
    default (per kind: "auto: 4n in 2D, 3n in 3D"), ``{paper}`` the paper's value and ``{<name>}``
    that parameter's default."""
    p = BY_NAME[name]
    default = p.default
    if default == AUTO:
        per_kind = {_KIND_NAMES[k]: v[name] for k, v in KIND_DEFAULTS.items()}
        shown = {k: f"{v:g}" if isinstance(v, float) else str(v) for k, v in per_kind.items()}
        default = "auto: " + (next(iter(shown.values())) if len(set(shown.values())) == 1 else
                              ", ".join(f"{v} in {k}" for k, v in shown.items()))
    return p.help.format(**DEFAULTS, default=default, paper=PAPER[name])


def numpydoc() -> str:
    """The parameters as a numpydoc "Other Parameters" section (for :func:`intrinsym.detect`'s docstring)."""
    lines = ["Other Parameters", "----------------"]
    for p in PARAMETERS:
        per_kind = " / ".join(f"{k}: {v[p.name]!r}" for k, v in KIND_DEFAULTS.items() if p.name in v)
        default = f"'auto', per kind ({per_kind})" if p.default == AUTO else repr(p.default)
        paper = "" if PAPER[p.name] == p.default else f"; paper reading {PAPER[p.name]!r}"
        lines.append(f"{p.name} : default {default}{paper}")
        lines.append(f"    [{p.stage}] {p.doc}.")
    return "\n".join(lines)
