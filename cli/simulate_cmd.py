"""`footms simulate`: forward simulation of a model file, or the simulate stage of a subject (seed 004)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import click

from cli.common import cli_errors, echo_lines, echo_warnings, load_model
from cli.stage_run import run_stages
from cli.options import ignore_component_option
from footms.engine.forward import SimulationError
from footms.pipeline.stages.simulate import simulate_command


@click.command("simulate")
@click.argument("target")
@click.option("--config", "config_file", type=click.Path(exists=True, dir_okay=False),
              help="MODEL: footms YAML with a 'simulate:' section (configs/simulate.yaml); required.")
@click.option("--out", "out", default=None, type=click.Path(file_okay=False),
              help="Output folder [MODEL: here; SUBJECT_DIR: its derivatives/.../simulate/].")
@click.option("--gravity-scale", "gravity_scale", type=float, default=None,
              help="MODEL: factor on the model's gravity (overrides the config).")
@click.option("--gravity-levels", "levels", default=None,
              help="SUBJECT_DIR: gravity scales, comma-separated [stance.gravity_levels: 1,0.8,0.6,0.4,0.2].")
@click.option("--calibrate/--no-calibrate", default=None,
              help="SUBJECT_DIR: fit the joint stiffness and damping at gravity 1.0 to the subject's IK.")
@click.option("--name", "name", default=None, help="MODEL: output file prefix (overrides the config).")
@click.option("--compile/--no-compile", "compile_", default=None,
              help="MODEL: native code for the equations of motion now / never (needs a C compiler; cached) "
              "[default: $FOOTMS_NATIVE: small models compiled once, large ones in the virtual machine].")
@ignore_component_option
def simulate(target: str, config_file: Optional[str], out: Optional[str], gravity_scale: Optional[float],
             levels: Optional[str], calibrate: Optional[bool], name: Optional[str], compile_: Optional[bool],
             ignore_component: tuple[str, ...] = ()) -> None:
    """Forward simulation of TARGET: a MODEL (.osim or embedded name) as --config says, or a
    SUBJECT_DIR (a folder with subject.yaml): seed 004's stance under scaled gravity.

    MODEL: writes OUT/<name>_states.sto (OpenSim's state names, rad, m), the applied generalized
    forces, the element forces, the energies and a figure. SUBJECT_DIR: the simulate stage
    (config section `stance`): signatures and the shock-transmission table per gravity level.
    An unstable run stops with the time and the element at fault.
    """
    if (Path(target) / "subject.yaml").is_file():
        try:
            g = None if levels is None else [float(x) for x in levels.split(",") if x.strip()]
        except ValueError:
            raise click.BadParameter(f"--gravity-levels {levels!r}: comma-separated numbers") from None
        over = {"gravity_levels": g, "calibrate": calibrate}
        run_stages(Path(target), ["simulate"], Path(out) if out else None,
                   overrides={"stance": {k: v for k, v in over.items() if v is not None}})
        return
    if config_file is None:
        raise click.UsageError("simulating a MODEL needs --config (a YAML file with a 'simulate:' section)")
    model = load_model(target, ignore_component)
    with cli_errors():
        try:
            lines, warned = simulate_command(model, config_file, out or ".", gravity_scale=gravity_scale,
                                             name=name, compile=compile_)
        except SimulationError as e:
            raise click.ClickException(str(e)) from None
    echo_warnings(warned)
    echo_lines(lines)
