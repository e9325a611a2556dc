"""The solver options of ``fpik track`` and ``fpik solve``, generated from the declarations.

Every solver's declared parameters (:mod:`fpik_pin.solvers.params`) become one option each;
an option the chosen solver does not take is an error.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from fpik_pin.exceptions import ParameterError
from fpik_pin.solvers import SOLVERS, Flag, Param, Solver, make_solver
from fpik_pin.tracking import JOINT_LIMITS


@dataclass(frozen=True)
class SolverOption:
    """A CLI flag for the solver parameters of one name, generated from their declarations.

    Attributes:
        flag: ``--`` and the parameter name with ``-`` for ``_`` (``--R-a``, ``--lambda-a``).
        param: The parameter name.
        kwargs: ``add_argument`` keywords (type, metavar, choices or action).
        help: What it is, its unit, and which solvers take it with which default.
        solvers: The registry names of the solvers that declare it.
        checked: True when argparse validates the value (every solver declares the same
            rule); else the chosen solver's declaration validates it in :func:`build_solver`.
    """

    flag: str
    param: str
    kwargs: dict[str, Any]
    help: str
    solvers: tuple[str, ...]
    checked: bool


def _argparse_type(decl: Param):
    """An argparse type from a declaration: its ParameterError becomes argparse's error."""

    def convert(text: str) -> Any:
        try:
            return decl.parse(text)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = decl.name
    return convert


def _option_help(declared: list[tuple[str, Param]], every: int) -> str:
    """Help per distinct (help, unit, rule), each with the solvers and their defaults.

    ``every``: the number of solvers; an option all of them take with one default says so.
    """
    groups: dict[tuple[str, str, str], list[tuple[str, str]]] = {}
    for solver, decl in declared:
        key = (decl.help, decl.unit, decl.cli_valid())
        groups.setdefault(key, []).append((solver, decl.default_text()))
    parts = []
    for (text, unit, valid), users in groups.items():
        defaults = {default for _, default in users}
        if len(users) == every and len(defaults) == 1:
            who = f"every solver (default {defaults.pop()})"
        else:
            who = "solvers (default): " + ", ".join(
                f"{solver} {default}" if default else solver for solver, default in users
            )
        parts.append(f"{text}{f' [{unit}]' if unit else ''}{f', {valid}' if valid else ''}; {who}")
    return " | ".join(parts).replace("%", "%%")  # argparse formats help with %


def solver_options(solvers: Mapping[str, type[Solver]] = SOLVERS) -> tuple[SolverOption, ...]:
    """One CLI option per parameter name declared by any of ``solvers`` (F and W last).

    Raises:
        TypeError: Solvers declare a switch (:class:`Flag`) and a valued parameter under one
            name: the CLI cannot give them one flag (a bug of the declarations).
    """
    by_name: dict[str, list[tuple[str, Param]]] = {}
    for solver, cls in solvers.items():
        for key, decl in cls.parameters().items():
            by_name.setdefault(key, []).append((solver, decl))
    shared = [k for k in by_name if k in Solver.parameters()]
    options = []
    for key in [*(k for k in by_name if k not in shared), *shared]:
        declared = by_name[key]
        first = declared[0][1]
        checked = len({decl.rule() for _, decl in declared}) == 1
        flags = {isinstance(decl, Flag) for _, decl in declared}
        if len(flags) > 1 or (True in flags and not checked):
            raise TypeError(f"parameter {key} is declared differently by solvers: {declared}")
        kwargs = first.cli_kwargs() if checked else {"metavar": first.metavar}
        if checked and "action" not in kwargs and "choices" not in kwargs:
            kwargs["type"] = _argparse_type(first)
        prefix = "--no-" if isinstance(first, Flag) and first.default else "--"
        options.append(
            SolverOption(
                flag=prefix + key.replace("_", "-"),
                param=key,
                kwargs=kwargs,
                help=_option_help(declared, len(solvers)),
                solvers=tuple(solver for solver, _ in declared),
                checked=checked,
            )
        )
    return tuple(options)


#: The solver options of ``fpik track`` and ``fpik solve``, from the registry's declarations.
SOLVER_OPTIONS: tuple[SolverOption, ...] = solver_options()


def _dest(option: SolverOption) -> str:
    return "solver_" + option.param


def add_solver_options(p: argparse.ArgumentParser, default: str, *, point_ik: bool = False) -> None:
    """``--solver`` and every solver option, each saying which solvers take it."""
    g = p.add_argument_group(
        "solver", "options apply only to the solvers listed; another one is an error"
    )
    exact_users = [name for name, cls in SOLVERS.items() if cls.uses_exact_model]
    g.add_argument(
        "--solver",
        default=default,
        choices=list(SOLVERS),
        help=f"the IK method (default {default}; fpi is the paper's"
        + "".join(f"; {name} uses the exact model" for name in exact_users)
        + ")",
    )
    g.add_argument(
        "--joint-limits",
        default="wrap" if point_ik else "clamp",
        choices=[*JOINT_LIMITS, "wrap"] if point_ik else list(JOINT_LIMITS),
        help=(
            "wrap (default: steps free, the converged q turned by whole turns into the limits, "
            "else continued clamped), clamp (every step within the limits) or ignore"
            if point_ik
            else "clamp (default: every commanded q stays within the nominal URDF's joint "
            "limits; joints without a range are left free, with a warning) or ignore (the "
            "paper's driver)"
        ),
    )
    for option in SOLVER_OPTIONS:
        g.add_argument(option.flag, dest=_dest(option), help=option.help, **option.kwargs)


def build_solver(args: argparse.Namespace, plant: Any) -> Solver:
    """The solver named by ``--solver`` with the options given (the exact model from ``plant``).

    Raises:
        ParameterError: An option that the solver does not take, or a bad value.
    """
    name = args.solver
    declared = SOLVERS[name].parameters()
    params: dict[str, Any] = {}
    for option in SOLVER_OPTIONS:
        value = getattr(args, _dest(option), None)
        if value is None:
            continue
        if option.param not in declared:
            valid = [o.flag for o in SOLVER_OPTIONS if o.param in declared]
            raise ParameterError(
                f"option {option.flag} does not apply to solver {name}; its options: "
                f"{', '.join(valid)}"
            )
        if not option.checked:
            try:
                value = declared[option.param].parse(value)
            except ParameterError as exc:
                raise ParameterError(f"option {option.flag}: {exc}") from None
        params[option.param] = value
    if hasattr(SOLVERS[name], "from_plant"):  # defaults taken from the plant (secant: noise)
        return SOLVERS[name].from_plant(plant, **params)
    return make_solver(name, plant=plant, **params)


__all__ = ["SOLVER_OPTIONS", "SolverOption", "add_solver_options", "build_solver", "solver_options"]
