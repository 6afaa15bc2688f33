"""topocert from Python: decide before training whether a continuous policy
can solve a constrained control task, and check the certificate.

    >>> import topocert
    >>> topocert.verify("specs/ring.toml")["verdict"]
    'continuous-infeasible'

A spec is a path (``spec=``, a ``str`` or ``os.PathLike``) or TOML text
(``text=``). Text specs resolve relative paths (a ``[map] image``) against
the current directory. (Text given as ``spec``, told apart by a newline,
still works but is deprecated.) The documents returned are typed
(:mod:`topocert.documents`).
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any, Dict, List, Optional, Tuple, Union, cast

from . import _native
from .documents import CheckDocument, FalsifyDocument, ProveDocument, Report

__version__ = _native.__version__
__all__ = [
    "SpecError",
    "InputError",
    "FileError",
    "verify",
    "check",
    "load_spec",
    "falsify",
    "prove",
    "make_env",
    "make_vec_env",
    "shipped_specs",
    "Report",
    "CheckDocument",
    "FalsifyDocument",
    "ProveDocument",
    "__version__",
]

Spec = Union[str, "os.PathLike[str]"]

InputError = _native.InputError
"""Input topocert cannot use (a ``ValueError``): an argument out of range, a
certificate or policy that does not read; :class:`SpecError` is one."""

FileError = _native.FileError
"""A file topocert could not read or write (an ``OSError``)."""


class SpecError(_native.InputError):
    """A spec that cannot be analyzed: it does not load, or X_init or X_goal
    leaves the constraint set (verdict ``invalid-spec``).

    ``problems`` lists every problem found, each a dict with ``file``,
    ``line``, ``key``, ``message``, ``help`` and ``text`` (the CLI's line).
    """

    def __init__(self, message: str, problems: List[Dict[str, Any]]):
        super().__init__(message)
        self.problems = problems


def _source(spec: Optional[Spec], text: Optional[str] = None) -> Tuple[str, Optional[str]]:
    """(path, text): a file, or TOML text named ``<text>.toml``."""
    if text is not None:
        if spec is not None:
            raise TypeError("give a spec path or text=, not both")
        return "<text>.toml", text
    if spec is None:
        raise TypeError("give a spec path, or its TOML as text=")
    if isinstance(spec, str) and "\n" in spec:
        warnings.warn(
            "TOML text as the spec argument is deprecated: pass it as text=",
            DeprecationWarning,
            stacklevel=3,
        )
        return "<text>.toml", spec
    return os.fspath(spec), None


def _result(ok: bool, payload: str) -> Dict[str, Any]:
    data: Dict[str, Any] = json.loads(payload)
    if not ok:
        raise SpecError(data["message"], data["problems"])
    return data


def load_spec(
    spec: Optional[Spec] = None,
    *,
    text: Optional[str] = None,
    cell: Optional[float] = None,
    max_cells: Optional[int] = None,
    max_vertices: Optional[int] = None,
    max_steps: Optional[int] = None,
) -> Dict[str, Any]:
    """Loads and validates a spec; returns its summary (name, axes, bounds,
    obstacles, the kinds of X_init and X_goal, whether it has ``[dynamics]``
    and ``[train]``, its sha256). Raises :class:`SpecError`."""
    path, text = _source(spec, text)
    return _result(*_native.load_spec(path, text, cell, max_cells, max_vertices, max_steps))


def verify(
    spec: Optional[Spec] = None,
    *,
    text: Optional[str] = None,
    cert: Optional[Union[str, "os.PathLike[str]"]] = None,
    cell: Optional[float] = None,
    max_cells: Optional[int] = None,
    max_vertices: Optional[int] = None,
    max_steps: Optional[int] = None,
    max_classes: int = 64,
    starts: int = 21,
) -> Report:
    """Verifies a spec, as ``topocert verify --json`` does; returns the report
    (DESIGN.md's JSON contract) as a dict. With ``cert``, writes the
    certificate there. Raises :class:`SpecError` for a spec that does not
    load or is ``invalid-spec``."""
    path, text = _source(spec, text)
    cert_path = None if cert is None else os.fspath(cert)
    return cast(Report, _result(
        *_native.verify(
            path, text, cell, max_cells, max_vertices, max_steps, max_classes, starts, cert_path
        )
    ))


def check(cert: Union[str, "os.PathLike[str]"]) -> CheckDocument:
    """Re-verifies a certificate file from its spec with exact geometry, as
    ``topocert check --json`` does, and returns that document:
    ``{"certificate", "valid", "verdict", "verdict_verified", "claims":
    [{"id", "kind", "outcome"}], "failure": None | {"claim", "why"}}``.
    ``outcome`` is ``verified``, ``failed`` or ``not-checked`` (check stops at
    the first failure). ``verdict_verified`` is true only for a valid
    certificate of a proved verdict (``continuous-infeasible``,
    ``infeasible``, ``invalid-spec``): a report verdict (``no-obstruction``,
    ``continuous-suboptimal``, ``inconclusive``) is not a proof. Raises
    ``OSError`` when the certificate or its spec cannot be read,
    ``ValueError`` when it is not a certificate this version reads."""
    return cast(CheckDocument, json.loads(_native.check(os.fspath(cert))))


def falsify(
    spec: Optional[Spec] = None,
    policy: Any = None,
    *,
    text: Optional[str] = None,
    starts: int = 1001,
    tol: float = 1e-9,
    modes: int = 1,
) -> FalsifyDocument:
    """Sweeps X_init with a policy trained anywhere and bisects to the starts
    where it fails, as ``topocert falsify --json`` does.

    ``policy(obs)`` takes an ``n x obs_dim`` float32 array (the observation
    layout of :func:`make_env`) and returns ``n x 2`` actions in [-1, 1], or
    ``(actions, modes)`` with one integer mode per row for a bifurcated
    policy (then pass ``modes`` >= 2 to locate its mode switches). Returns
    ``{"verdict", "critical_states", "policy": {"pieces": [...]}, ...}``:
    per piece of X_init the swept starts, the failing starts found (start,
    time and place of the violation, trajectory, how it was found), the jumps
    between classes and the mode switches. The verifier runs first, so
    ``verdict`` says whether a failure must exist (``continuous-infeasible``
    for a continuous policy).

    ``modes`` is in 1..=64 (the limit of ``topocert falsify --modes``) and
    the policy's modes in 0..modes-1; anything else is a ``ValueError``. An
    exception raised by the policy stops the sweep: KeyboardInterrupt (a
    Ctrl-C), SystemExit and GeneratorExit propagate unchanged, any other
    exception becomes a ``ValueError`` ("the policy failed: ...") whose
    ``__cause__`` is the policy's exception."""
    if policy is None:
        raise TypeError("falsify needs a policy")
    path, text = _source(spec, text)
    return cast(FalsifyDocument, _result(*_native.falsify(path, text, policy, starts, tol, modes)))


def prove(
    spec: Union[str, "os.PathLike[str]"],
    policy: Union[str, "os.PathLike[str]"],
    *,
    max_depth: int = 18,
    time_limit: Optional[float] = None,
    cert: Optional[Union[str, "os.PathLike[str]"]] = None,
    pieces: Optional[str] = None,
) -> ProveDocument:
    """Proves a trained policy (a run directory of ``topocert train``, or an
    ONNX MLP ``*.onnx`` of Gemm, MatMul, Add, Relu, Tanh and Clip nodes) safe
    and at the goal from every start of the spec's X_init, piece by piece,
    as ``topocert prove --json -`` does, and returns that document:
    ``{"pieces": [{"depth", "index", "s", "status", ...}], "proven_length",
    "length", "fraction", "stopped_early", "bounded"}``; ``status`` is
    ``proven``, ``fails`` (``act`` fails from ``start``) or ``undecided``.
    With ``cert``, writes the certificate that :func:`check` re-verifies.
    ``pieces="K/N"`` proves only part K of N dyadic parts of X_init (N a
    power of two), as ``prove --pieces K/N``. This package has no ONNX
    runtime, so an ONNX policy's unproven pieces are ``undecided``; the CLI
    (``topocert prove``, with tract) tells ``fails`` apart. Raises
    ``ValueError`` for a spec or policy it cannot read or bound."""
    cert_path = None if cert is None else os.fspath(cert)
    return cast(
        ProveDocument,
        json.loads(
            _native.prove(os.fspath(spec), os.fspath(policy), max_depth, time_limit, cert_path, pieces)
        ),
    )


def make_env(
    spec: Optional[Spec] = None,
    render_mode: Optional[str] = None,
    reward_mode: str = "train",
    *,
    text: Optional[str] = None,
) -> Any:
    """A ``gymnasium.Env`` from a spec with a ``[train]`` section
    (:mod:`topocert.envs`; needs ``gymnasium``)."""
    from .envs import make_env as make

    return make(spec, render_mode=render_mode, reward_mode=reward_mode, text=text)


def make_vec_env(
    spec: Optional[Spec] = None,
    num_envs: int = 1,
    reward_mode: str = "train",
    *,
    text: Optional[str] = None,
) -> Any:
    """A ``gymnasium.vector.VectorEnv`` of ``num_envs`` environments of a spec,
    stepped together in Rust (:mod:`topocert.envs`; needs ``gymnasium``)."""
    from .envs import make_vec_env as make

    return make(spec, num_envs, reward_mode=reward_mode, text=text)


def shipped_specs() -> Dict[str, str]:
    """The specs shipped with this version (the repository's ``specs/``,
    embedded in the extension): ``{"specs/bypass.toml": toml_text, ...}``.
    Each can be given to :func:`verify` or :func:`make_env` as text."""
    return dict(_native.shipped_specs())


def _register_shipped() -> None:
    """``gymnasium.make("topocert/Bypass-v0")`` and the like for every
    shipped spec with a ``[train]`` section."""
    try:
        import gymnasium
    except ImportError:
        return
    for path, text in _native.shipped_specs():
        if "\n[train]" not in text:
            continue
        stem = os.path.basename(path)[: -len(".toml")]
        env_id = "topocert/" + "".join(w.capitalize() for w in stem.split("-")) + "-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="topocert.envs:TopocertEnv", kwargs={"text": text})


_register_shipped()
