"""The ``hrsm`` command line.

Every command has ``--help``. Errors hrsm detects (bad parameters, bad files) print one line
naming the problem and exit with code 2, without a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from hrsm.errors import HrsmError

app = typer.Typer(
    help="hrsm: control and simulation of hyper-redundant space manipulators.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _fail(error: HrsmError) -> None:
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


@app.command()
def urdf(
    check: Annotated[
        bool, typer.Option("--check", help="Fail if the committed files differ from the tables.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Folder to write to (default: the repo's urdf/).")
    ] = None,
) -> None:
    """Generate urdf/hrsm_scenario{1,2}.urdf from the paper's tables (or check them)."""
    from hrsm.model.urdf import check_paper_urdfs, write_paper_urdfs

    if check:
        problems = check_paper_urdfs(out)
        for problem in problems:
            typer.echo(problem, err=True)
        if problems:
            raise typer.Exit(code=1)
        typer.echo("urdf: both files match the parameter tables")
        return
    for path in write_paper_urdfs(out):
        typer.echo(f"wrote {path}")


@app.command()
def info() -> None:
    """Print a summary of both paper models, with fixed and attitude-free base."""
    from hrsm.model import Robot

    try:
        for scenario in (1, 2):
            for base in ("fixed", "attitude"):
                typer.echo("\n".join(Robot.paper(scenario, base).summary().lines()))
    except HrsmError as error:
        _fail(error)


@app.command()
def demo() -> None:
    """The main job: summarise the models (later issues extend this to the paper's runs)."""
    info()


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except HrsmError as error:  # pragma: no cover - commands catch their own
        typer.echo(f"error: {error}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
