"""``trainer``: the offline trainer as a ROS 2 node: runs (or resumes) a campaign, fits the model,
and publishes its progress on ``/diagnostics``.

Parameters come from ``config/trainer.yaml`` (``--ros-args --params-file config/trainer.yaml``):
``preset``, ``out`` (required), ``workers``, ``scheduler`` (and its TLS files ``tls_ca_file``,
``tls_cert``, ``tls_key``), ``seed`` and every preset's keys as
``presets.<name>.<key>``. The heavy work runs in worker processes started with the ``spawn``
method (they never start rclpy); this process only schedules, records and reports. The node exits
when the model is written (exit code 0) or the campaign fails (1); interrupted, the campaign resumes
on the next start with the same ``out``.
"""
from __future__ import annotations

from typing import Sequence

from elm_footstep.nodes.common import AT_LEAST_0, NodeSpec, PERIOD_S, Param, run_node


def _preset_params() -> tuple[Param, ...]:
    """``presets.<name>.<key>`` for every preset of config/trainer.yaml, defaults from that file."""
    from elm_footstep.trainer.presets import PRESET_NAMES, TrainerPreset, load_preset

    out = []
    for name in PRESET_NAMES:
        try:
            preset = load_preset(name)
        except (FileNotFoundError, ValueError):
            preset = TrainerPreset(name=name)
        for key, value in preset.flat().items():
            out.append(Param(f"presets.{name}.{key}", value, f"preset {name}: {key} (see TrainerPreset)",
                             element=float if isinstance(value, list) else None))
    return tuple(out)


PARAMS = (
    Param("preset", "tiny", "campaign preset of config/trainer.yaml, e.g. tiny (tests), small, medium_tuned "
                            "(the shipped model), paper; an unknown name is answered with the list"),
    Param("out", "", "campaign directory (required; an existing campaign there is resumed)"),
    Param("workers", 0, "local worker processes (0 = all cores)", range=AT_LEAST_0),
    Param("scheduler", "", "Dask scheduler tls://HOST:PORT (with tls_ca_file, tls_cert, tls_key) or tcp://HOST:PORT "
                           "(unencrypted, unauthenticated: trusted networks only); '' = a local process pool"),
    Param("tls_ca_file", "", "CA certificate (PEM) of a tls:// scheduler and its workers"),
    Param("tls_cert", "", "the node's client certificate (PEM), signed by that CA"),
    Param("tls_key", "", "the node's private key (PEM; '' if tls_cert holds it)"),
    Param("seed", 1, "campaign seed"),
    Param("with_bags", "", "also fit on the bags of these earlier campaign directories (comma-separated; "
                           "the CLI's --with-bags)"),
    Param("diagnostics_period_s", 1.0, "period of the progress report on /diagnostics, s", range=PERIOD_S),
) + _preset_params()


SPEC = NodeSpec(
    name="trainer",
    executable="trainer",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.trainer_node:TrainerNode",  # imported when the node is built: --help needs no rclpy
    notes="Example: trainer --ros-args --params-file config/trainer.yaml -p preset:=tiny -p out:=/tmp/campaign\n"
          "Publishes: /diagnostics (diagnostic_msgs/DiagnosticArray): done, total, wave, last case, elapsed_s.",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(SPEC, argv)


if __name__ == "__main__":
    raise SystemExit(main())
