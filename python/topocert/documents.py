"""The documents topocert returns, as ``TypedDict``s: the verify report
(DESIGN.md's JSON contract), the check document, the falsify document and
the prove document. They describe the same JSON the CLI writes with
``--json``; keys that only some specs have (three axes, ``[dynamics]``, a
cost gap) are in the ``total=False`` part."""

from __future__ import annotations

from typing import Any, Dict, List, Literal, Optional, TypedDict

Verdict = Literal[
    "continuous-infeasible",
    "continuous-suboptimal",
    "infeasible",
    "no-obstruction",
    "inconclusive",
    "invalid-spec",
]


class Reason(TypedDict):
    kind: str
    detail: str


class _TopologyRequired(TypedDict):
    cells: List[int]
    cell: float
    components: int
    holes: int
    free_cells: int
    mixed_cells: int
    blocked_cells: int


class Topology(_TopologyRequired, total=False):
    periodic: bool
    voids: int


class _SetReportRequired(TypedDict):
    contractible: Optional[bool]
    witness: Optional[Dict[str, Any]]
    proof: Optional[str]
    undecided: Optional[str]


class SetReport(_SetReportRequired, total=False):
    lift_time: float


class _ClassRowRequired(TypedDict):
    id: int
    label: str
    sides: List[bool]
    homotopy_classes: List[str]
    feasible: int
    infeasible: int
    undecided: int
    optimal: int


class ClassRow(_ClassRowRequired, total=False):
    # starts whose inner program of this class was not solved: its
    # certified cost bound there lies above the start's optimum (absent: 0)
    dominated: int


# the best single class and what it costs over the per-start optimum
# ("class" is a keyword, hence the functional form)
Gap = TypedDict("Gap", {"class": int, "mean": float, "worst": float})


class ClassStats(TypedDict, total=False):
    classes: int
    starts: int
    solves: int
    solves_per_s: float
    graph: Optional[Dict[str, Any]]


class _ReportRequired(TypedDict):
    version: int
    tool_version: str
    spec: str
    verdict: Verdict
    reasons: List[Reason]
    topology: Topology
    init: SetReport
    goal: SetReport
    classes: List[ClassRow]
    critical_states: List[List[float]]
    required_modes: Optional[int]
    certificate: Optional[str]
    tolerance: float
    timings_ms: Dict[str, float]


class Report(_ReportRequired, total=False):
    """``topocert verify --json``: :func:`topocert.verify`."""

    class_stats: ClassStats
    gap: Gap
    axes: List[str]
    third: Dict[str, Any]
    warnings: List[str]


class ClaimOutcome(TypedDict):
    id: str
    kind: str
    outcome: Literal["verified", "failed", "not-checked"]


class CheckFailure(TypedDict):
    claim: str
    why: str


class CheckDocument(TypedDict):
    """``topocert check --json``: :func:`topocert.check`."""

    certificate: str
    valid: bool
    verdict: str
    verdict_verified: bool
    claims: List[ClaimOutcome]
    failure: Optional[CheckFailure]


class FalsifyPiece(TypedDict, total=False):
    source: str
    length: float
    starts: int
    ok: int
    unsafe_starts: int
    missed_goal: int
    falsified: Dict[str, Any]
    switches: List[Dict[str, Any]]
    switch_failures: List[Dict[str, Any]]


class FalsifyPolicy(TypedDict, total=False):
    pieces: List[FalsifyPiece]


class FalsifyDocument(TypedDict, total=False):
    """:func:`topocert.falsify`: the verdict, the verifier's critical states
    and, per piece of X_init, the sweep and the failing starts found."""

    verdict: Verdict
    critical_states: List[List[float]]
    policy: FalsifyPolicy


class ProvePiece(TypedDict, total=False):
    depth: int
    index: int
    s: List[float]
    status: Literal["proven", "fails", "undecided"]
    start: List[float]
    why: str


class ProveDocument(TypedDict):
    """``topocert prove --json``: :func:`topocert.prove`."""

    pieces: List[ProvePiece]
    proven_length: float
    length: float
    measure: str
    fraction: float
    stopped_early: bool
    bounded: int
