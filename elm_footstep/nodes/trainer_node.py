"""The ``trainer`` node's rclpy class, :class:`TrainerNode`: runs the campaign in a thread and
publishes its progress on ``/diagnostics``. Its parameters, ``--help`` and ``main()`` are in
``elm_footstep.nodes.trainer``, which imports this module only when it builds the node.
"""
from __future__ import annotations

import multiprocessing
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.task import Future

from elm_footstep.nodes.common import StartupError, declare_parameters, wall_timer
from elm_footstep.nodes.trainer import PARAMS
from elm_footstep.trainer import PRESET_NAMES, TrainerPreset, train
from elm_footstep.trainer.campaign import SchedulerTLS, scheduler_security


class TrainerNode(Node):
    """Runs (or resumes) the campaign in a thread; its progress goes to /diagnostics."""

    def __init__(self) -> None:
        super().__init__("trainer")
        p = self.p = declare_parameters(self, PARAMS)
        if p.preset not in PRESET_NAMES:
            raise StartupError(f"parameter 'preset' must be one of {', '.join(PRESET_NAMES)}, got {p.preset!r}")
        if not p.out:
            raise StartupError("parameter 'out' (the campaign directory) is required")
        if p.workers < 0:
            raise StartupError("parameter 'workers' must be >= 0")
        self.tls = SchedulerTLS(p.tls_ca_file, p.tls_cert, p.tls_key)
        try:
            scheduler_security(p.scheduler, self.tls)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        prefix = f"presets.{p.preset}."
        values = {k[len(prefix):]: v for k, v in vars(p).items() if k.startswith(prefix)}
        try:
            self.preset = TrainerPreset.from_mapping(p.preset, values)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        self.pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.finished = Future()
        self.exit_code = 0
        self._progress: dict[str, Any] = {"done": 0, "total": self.preset.n_cases + self.preset.undisturbed_cases, "wave": 0}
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
                                  mp_context=multiprocessing.get_context("spawn"), tls=self.tls)
        except Exception as exc:  # noqa: BLE001 - reported, and the node exits non-zero
            self._error = f"{type(exc).__name__}: {exc}"
            self.exit_code = 1
        self._report()
        if not self.finished.done():
            self.finished.set_result(self.exit_code)

    def _report(self) -> None:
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
