"""``trainer``: the offline trainer as a ROS 2 node: runs (or resumes) a campaign, fits the model,
and publishes its progress on ``/diagnostics``.

Parameters come from ``config/trainer.yaml`` (``--ros-args --params-file config/trainer.yaml``):
``preset``, ``out`` (required), ``workers``, ``scheduler``, ``seed`` and every preset's keys as
``presets.<name>.<key>``. The heavy work runs in worker processes started with the ``spawn``
method (they never start rclpy); this process only schedules, records and reports. The node exits
when the model is written (exit code 0) or the campaign fails (1); interrupted, the campaign resumes
on the next start with the same ``out``.
"""
from __future__ import annotations

import sys
import threading
import time
from typing import Any, Sequence

from elm_footstep.nodes.common import NodeSpec, Param, StartupError, declare_parameters, run_node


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
    Param("preset", "tiny", "campaign preset of config/trainer.yaml, e.g. tiny (tests), small, medium_wide "
                            "(the shipped model), paper; an unknown name is answered with the list"),
    Param("out", "", "campaign directory (required; an existing campaign there is resumed)"),
    Param("workers", 0, "local worker processes (0 = all cores)"),
    Param("scheduler", "", "Dask scheduler tcp://HOST:PORT ('' = a local process pool)"),
    Param("seed", 1, "campaign seed"),
    Param("with_bags", "", "also fit on the bags of these earlier campaign directories (comma-separated; "
                           "the CLI's --with-bags)"),
    Param("diagnostics_period_s", 1.0, "period of the progress report on /diagnostics, s"),
) + _preset_params()


def _make_node() -> Any:
    import multiprocessing

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.node import Node
    from rclpy.task import Future

    from elm_footstep.nodes.common import wall_timer
    from elm_footstep.trainer import PRESET_NAMES, TrainerPreset, train

    class TrainerNode(Node):
        def __init__(self) -> None:
            super().__init__("trainer")
            p = self.p = declare_parameters(self, PARAMS)
            if p.preset not in PRESET_NAMES:
                raise StartupError(f"parameter 'preset' must be one of {', '.join(PRESET_NAMES)}, got {p.preset!r}")
            if not p.out:
                raise StartupError("parameter 'out' (the campaign directory) is required")
            if p.workers < 0:
                raise StartupError("parameter 'workers' must be >= 0")
            prefix = f"presets.{p.preset}."
            values = {k[len(prefix):]: v for k, v in vars(p).items() if k.startswith(prefix)}
            try:
                self.preset = TrainerPreset.from_mapping(p.preset, values)
            except ValueError as exc:
                raise StartupError(str(exc)) from None
            self.pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            self._types = (DiagnosticArray, DiagnosticStatus, KeyValue)
            self.finished = Future()
            self.exit_code = 0
            self._progress: dict[str, Any] = {"done": 0, "total": self.preset.n_cases, "wave": 0}
            self._lock = threading.Lock()
            self._t0 = time.monotonic()
            self._summary: dict[str, Any] | None = None
            self._error: str | None = None
            wall_timer(self, p.diagnostics_period_s, self._report)
            self._thread = threading.Thread(target=self._work, name="campaign", daemon=True)
            self._thread.start()
            self.get_logger().info(f"training preset {self.preset.name!r} in {p.out} "
                                   f"({self.preset.n_cases} cases, {p.scheduler or 'local process pool'})")

        def _on_progress(self, info: dict[str, Any]) -> None:
            r = info["result"]
            with self._lock:
                self._progress = {"done": info["done"], "total": info["total"], "wave": info["wave"],
                                  "waves": info["waves"], "last_case": r.index, "last_cost": r.cost,
                                  "last_ip_cost": r.ip_cost, "last_rollouts": r.evaluations}
            self.get_logger().info(f"{info['done']}/{info['total']} cases (wave {info['wave']}/{info['waves']}): "
                                   f"case {r.index} cost {r.ip_cost:.1f} -> {r.cost:.1f} in {r.evaluations} rollouts")

        def _work(self) -> None:
            p = self.p
            extra = [d.strip() for d in p.with_bags.split(",") if d.strip()]
            command = (f"ros2 run elm_footstep trainer --ros-args -p preset:={p.preset} -p out:={p.out} "
                       f"-p seed:={p.seed}" + (f" -p with_bags:={','.join(extra)}" if extra else ""))
            try:
                # spawn: workers never inherit this process's rclpy/DDS state
                self._summary = train(self.preset, p.out, seed=p.seed, workers=p.workers, scheduler=p.scheduler,
                                      command=command, progress=self._on_progress, extra_campaigns=extra,
                                      mp_context=multiprocessing.get_context("spawn"))
            except Exception as exc:  # noqa: BLE001 - reported, and the node exits non-zero
                self._error = f"{type(exc).__name__}: {exc}"
                self.exit_code = 1
            self._report()
            if not self.finished.done():
                self.finished.set_result(self.exit_code)

        def _report(self) -> None:
            DiagnosticArray, DiagnosticStatus, KeyValue = self._types
            with self._lock:
                values = dict(self._progress)
            values["elapsed_s"] = time.monotonic() - self._t0
            status = DiagnosticStatus(name="trainer", hardware_id="elm_footstep_trainer")
            if self._error:
                status.level, status.message = DiagnosticStatus.ERROR, self._error
            elif self._summary is not None:
                status.level = DiagnosticStatus.OK
                status.message = f"model written: test error {self._summary['test_rmse_mm']:.2f} mm"
                values.update({k: v for k, v in self._summary.items() if isinstance(v, (int, float))})
            else:
                status.level = DiagnosticStatus.OK
                status.message = f"{values['done']}/{values['total']} cases"
            status.values = [KeyValue(key=str(k), value=f"{v:.6g}" if isinstance(v, float) else str(v))
                             for k, v in values.items()]
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            arr.status.append(status)
            self.pub.publish(arr)

        def close(self) -> None:
            if self._error:
                sys.stderr.write(f"[trainer] campaign failed: {self._error}\n")
            elif self._summary is not None:
                s = self._summary
                sys.stderr.write(f"[trainer] {s['campaign_cases']:.0f} cases, {s['dataset_train_tuples']:.0f} "
                                 f"training tuples, test error {s['test_rmse_mm']:.2f} mm -> {s['model_xml']}\n")
            else:
                sys.stderr.write(f"[trainer] stopped with {self._progress['done']}/{self._progress['total']} "
                                 f"cases finished; start again with the same 'out' to resume\n")

    return TrainerNode()


SPEC = NodeSpec(
    name="trainer",
    executable="trainer",
    summary=__doc__ or "",
    params=PARAMS,
    factory=_make_node,
    notes="Example: trainer --ros-args --params-file config/trainer.yaml -p preset:=tiny -p out:=/tmp/campaign\n"
          "Publishes: /diagnostics (diagnostic_msgs/DiagnosticArray): done, total, wave, last case, elapsed_s.",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(SPEC, argv)


if __name__ == "__main__":
    raise SystemExit(main())
