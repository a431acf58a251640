"""What every elm_footstep node shares: parameter tables, ``--help``, params-file checks, ``main()``.

A node module declares its parameters once, as a tuple of :class:`Param`, and calls
:func:`run_node`. ``--help`` is answered from that table before rclpy is imported; params files
given with ``--ros-args --params-file FILE`` are checked against it before ``rclpy.init`` so a
malformed file, an unknown parameter or a wrongly typed value fails at start-up with a message that
names the file and the parameter (rcl's own parser error is not that clear).
"""
from __future__ import annotations

import functools
import gc
import logging
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable, Sequence

import numpy as np
import yaml

_log = logging.getLogger(__name__)

EXIT_OK, EXIT_STARTUP = 0, 2
_INT64 = (-2**63, 2**63 - 1)
# Parameters every rclpy node has; allowed in params files of any node.
_BUILTIN_PARAMS = ("use_sim_time", "start_type_description_service")
_TYPE_NAMES = {bool: "bool", int: "integer", float: "double", str: "string"}


#: Ranges of :class:`Param` (inclusive): a duration, a rate or a count that may be zero; a count of at
#: least one; a timer period (rclpy refuses zero).
AT_LEAST_0 = (0, math.inf)
AT_LEAST_1 = (1, math.inf)
PERIOD_S = (1e-3, math.inf)


class StartupError(Exception):
    """A node cannot start (bad parameter, missing file, unknown type); the message says why."""


@dataclass(frozen=True)
class Param:
    """One ROS parameter: name, default, one-line description (with units), element type for lists,
    and the closed range ``(low, high)`` a number must lie in (declared to ROS as its
    FloatingPointRange/IntegerRange, so ``ros2 param describe`` shows it).

    Every parameter is read once, when the node is built, and declared ``read_only``: a node applies
    none of them at run time, so ``ros2 param set`` of one is refused with the reason (rclpy's own
    ``use_sim_time`` stays settable)."""

    name: str
    default: Any
    description: str
    element: type | None = None  # element type of a list parameter (needed when the default is [])
    range: tuple[float, float] | None = None  # inclusive bounds of a numeric scalar (inf allowed)

    @property
    def kind(self) -> type:
        return list if isinstance(self.default, (list, tuple)) else type(self.default)

    @property
    def element_type(self) -> type:
        if self.element is not None:
            return self.element
        if self.default:
            return type(self.default[0])
        return str

    def type_label(self) -> str:
        if self.kind is list:
            return f"{_TYPE_NAMES[self.element_type]}[]"
        return _TYPE_NAMES[self.kind]

    def check(self, value: Any) -> str | None:
        """Why ``value`` cannot be this parameter's value (None when it can)."""
        def fits(v: Any, t: type) -> bool:
            if t is float:
                return isinstance(v, float)
            if t is int:
                return isinstance(v, int) and not isinstance(v, bool)
            return isinstance(v, t)
        if self.kind is list:
            if not isinstance(value, list):
                return f"must be a list of {_TYPE_NAMES[self.element_type]}"
            bad = [v for v in value if not fits(v, self.element_type)]
            if bad:
                return f"must be a list of {_TYPE_NAMES[self.element_type]} ({bad[0]!r} is not)"
            return None
        if not fits(value, self.kind):
            hint = " (write e.g. 1.0, not 1)" if self.kind is float and isinstance(value, int) else ""
            return f"must be a {_TYPE_NAMES[self.kind]}, got {type(value).__name__} {value!r}{hint}"
        if self.range is not None and not self.range[0] <= value <= self.range[1]:  # NaN fails too
            return f"must be {self.range_label()}, got {value!r}"
        return None

    def range_label(self) -> str:
        """``>= 0`` or ``in [0, 65535]``."""
        low, high = self.range or (-math.inf, math.inf)
        return f">= {low:g}" if high == math.inf else f"in [{low:g}, {high:g}]"

    def descriptor(self) -> Any:
        """The rcl_interfaces ParameterDescriptor: description, read_only, range."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        descriptor = ParameterDescriptor(description=self.description, read_only=True)
        if self.range is not None:
            low, high = self.range
            if self.kind is float:
                descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
            else:
                descriptor.integer_range = [IntegerRange(from_value=int(max(low, _INT64[0])),
                                                         to_value=int(min(high, _INT64[1])), step=0)]
        return descriptor


@dataclass(frozen=True)
class NodeSpec:
    """What ``main()`` needs to know about a node before rclpy exists."""

    name: str                       # default node name
    executable: str                 # console script name
    summary: str                    # one paragraph for --help
    params: tuple[Param, ...]
    node_class: str                 # "module:Class" of the rclpy node, imported and built after rclpy.init
    notes: str = ""                 # extra --help text (topics, keys)
    #: (old name, new name) of parameters renamed: an old name given is refused with the new one (rclpy would
    #: ignore a ``-p`` of a name the node does not declare, and the node would run on the default)
    renamed_params: tuple[tuple[str, str], ...] = ()

    @property
    def graceful_stop(self) -> bool:
        """SIGINT/SIGTERM complete the node's ``finished`` future instead of interrupting it, so a
        callback is never cut off mid-way (the recorder never stops inside a bag write): the nodes
        of :data:`elm_footstep.nodes.entry.GRACEFUL`, whose console scripts take both signals first."""
        from .entry import GRACEFUL

        return self.executable in GRACEFUL


def build_node(spec: NodeSpec) -> Any:
    """The node of ``spec``: its class module is imported only here (the node modules answer ``--help``
    and check parameter files without rclpy; the class modules import rclpy at their top)."""
    import importlib

    module, _, cls = spec.node_class.partition(":")
    return getattr(importlib.import_module(module), cls)()


def split_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """argv[1:] -> (user arguments, ROS arguments: everything from the first ``--ros-args`` on)."""
    args = list(argv[1:])
    if "--ros-args" in args:
        i = args.index("--ros-args")
        return args[:i], args[i:]
    return args, []


def help_text(spec: NodeSpec) -> str:
    lines = [
        f"usage: {spec.executable} [--help] [--ros-args [-p NAME:=VALUE]... [--params-file FILE]...]",
        f"       (or: ros2 run elm_footstep {spec.executable} --ros-args ...)",
        "",
        spec.summary.strip().replace("``", ""),
        "",
        f"Parameters of node '{spec.name}' (YAML files use the '/**: ros__parameters:' form):",
    ]
    width = max(len(p.name) for p in spec.params) if spec.params else 0
    for p in spec.params:
        lines.append(f"  {p.name.ljust(width)}  {p.type_label():9s} default {_yaml(p.default)}")
        lines.append(f"  {' ' * width}  {p.description}")
    lines.append(f"  {'use_sim_time'.ljust(width)}  {'bool':9s} default false")
    lines.append(f"  {' ' * width}  take time from /clock (every node honours it)")
    if spec.notes:
        lines += ["", spec.notes.strip()]
    return "\n".join(lines) + "\n"


def _yaml(value: Any) -> str:
    """A default as it is written in a params file."""
    text = yaml.safe_dump(list(value) if isinstance(value, tuple) else value, default_flow_style=True)
    return text.replace("\n...\n", "").strip()


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, sub in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), sub, out)
    else:
        out[prefix] = value


def _applies(pattern: str, node_name: str) -> bool:
    pattern = str(pattern)
    if pattern in ("/**", "**"):
        return True
    last = pattern.rstrip("/").split("/")[-1]
    return last in (node_name, "*")


def _node_name_override(ros_args: Sequence[str], default: str) -> str:
    for i, arg in enumerate(ros_args):
        if arg in ("-r", "--remap") and i + 1 < len(ros_args):
            rule = ros_args[i + 1]
            if rule.startswith("__node:=") or rule.startswith("__name:="):
                return rule.split(":=", 1)[1]
    return default


def check_params_files(spec: NodeSpec, ros_args: Sequence[str]) -> None:
    """Validate every ``--params-file`` for this node, and refuse the old name of a renamed parameter (in a file or
    a ``-p``); raise StartupError naming file and parameter."""
    node_name = _node_name_override(ros_args, spec.name)
    known = {p.name: p for p in spec.params}
    renamed = dict(spec.renamed_params)
    for i, arg in enumerate(ros_args):  # -p NAME:=VALUE of an old name
        if arg in ("-p", "--param") and i + 1 < len(ros_args):
            name = ros_args[i + 1].partition(":=")[0]
            if name in renamed:
                raise StartupError(f"parameter {name!r} was renamed to {renamed[name]!r} (-p {renamed[name]}:=VALUE)")
    for i, arg in enumerate(ros_args):
        if arg != "--params-file":
            continue
        if i + 1 >= len(ros_args):
            raise StartupError("--params-file needs a file name")
        path = Path(ros_args[i + 1])
        if not path.is_file():
            raise StartupError(f"params file {path} does not exist")
        try:
            document = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise StartupError(f"params file {path} cannot be read: {exc}") from None
        except yaml.YAMLError as exc:
            raise StartupError(f"params file {path} is not valid YAML: {exc}") from None
        if not isinstance(document, dict) or not document:
            raise StartupError(
                f"params file {path} must map node names to 'ros__parameters', e.g.\n"
                f"/**:\n  ros__parameters:\n    {spec.params[0].name if spec.params else 'name'}: ...")
        for pattern, section in document.items():
            if not isinstance(section, dict) or "ros__parameters" not in section:
                raise StartupError(f"params file {path}: section {pattern!r} has no 'ros__parameters' mapping")
            extra = set(section) - {"ros__parameters"}
            if extra:
                raise StartupError(f"params file {path}: section {pattern!r} has unexpected keys {sorted(extra)}")
            params = section["ros__parameters"]
            if params is None:
                continue
            if not isinstance(params, dict):
                raise StartupError(f"params file {path}: {pattern!r} ros__parameters must be a mapping")
            if not _applies(pattern, node_name):
                continue
            flat: dict[str, Any] = {}
            _flatten("", params, flat)
            for name, value in flat.items():
                if name.startswith("qos_overrides."):
                    # no publisher or subscription takes QoSOverridingOptions: rclpy would ignore it
                    raise StartupError(
                        f"params file {path}: {name!r}: node '{node_name}' takes no QoS overrides (its topics' "
                        f"QoS is fixed; see the QoS column of docs/nodes.md)")
                if name in _BUILTIN_PARAMS:
                    if name == "use_sim_time" and not isinstance(value, bool):
                        raise StartupError(f"params file {path}: parameter 'use_sim_time' must be true or false")
                    continue
                param = known.get(name)
                if param is None and name in renamed:
                    raise StartupError(f"params file {path}: parameter {name!r} was renamed to {renamed[name]!r}")
                if param is None:
                    raise StartupError(
                        f"params file {path}: node '{node_name}' has no parameter {name!r} "
                        f"(it has: {', '.join(sorted(known))}; parameters of other nodes go under their node name)")
                problem = param.check(value)
                if problem:
                    raise StartupError(f"params file {path}: parameter {name!r} {problem}")


def declare_parameters(node: Any, params: Sequence[Param]) -> SimpleNamespace:
    """Declare ``params`` on ``node`` (description, range, read_only: :meth:`Param.descriptor`) and
    return their values by name. A callback then refuses, with the reason, every later change of them
    (``ros2 param set``): the node read them once, here, and would silently ignore a new value."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.parameter import Parameter

    array_types = {str: Parameter.Type.STRING_ARRAY, float: Parameter.Type.DOUBLE_ARRAY,
                   int: Parameter.Type.INTEGER_ARRAY, bool: Parameter.Type.BOOL_ARRAY}
    values: dict[str, Any] = {}
    for p in params:
        descriptor = p.descriptor()
        try:
            if p.kind is list:
                value = node.declare_parameter(p.name, array_types[p.element_type], descriptor).value
                value = list(p.default) if value is None else list(value)
            else:
                value = node.declare_parameter(p.name, p.default, descriptor).value
        except InvalidParameterTypeException as exc:
            hint = " (write e.g. 2.0, not 2)" if p.kind is float else ""
            raise StartupError(f"parameter {p.name!r} must be a {p.type_label()}{hint}: {exc}") from None
        except InvalidParameterValueException as exc:  # outside the declared range
            # rclpy's text: "Invalid parameter value (VALUE) for parameter. Reason: ..."
            given = str(exc.args[0] if exc.args else exc).partition("(")[2].partition(")")[0]
            raise StartupError(f"parameter {p.name!r} must be {p.range_label()}, got {given}") from None
        problem = p.check(value)
        if problem:
            raise StartupError(f"parameter {p.name!r} {problem}")
        values[p.name] = value
    node.add_on_set_parameters_callback(functools.partial(_refuse_changes, frozenset(p.name for p in params)))
    return SimpleNamespace(**values)


def _refuse_changes(names: frozenset[str], parameters: Sequence[Any]) -> Any:
    """On-set callback of :func:`declare_parameters`: no change of a start-up parameter (rclpy already
    refuses read_only ones; this also covers a node that bypasses descriptors, with the same reason)."""
    from rcl_interfaces.msg import SetParametersResult

    fixed = [p.name for p in parameters if p.name in names]
    if fixed:
        return SetParametersResult(successful=False, reason=(
            f"{', '.join(fixed)}: read at start-up, cannot change at run time (restart the node with "
            f"-p {fixed[0]}:=VALUE)"))
    return SetParametersResult(successful=True)


EXECUTORS = ("events", "single")

#: The executor parameter of the 400 Hz nodes (the sim bridge and the policy node).
EXECUTOR_PARAM = Param(
    "executor", "events",
    "rclpy executor: 'events' (rclpy.experimental.EventsExecutor: callbacks dispatched from C++, the "
    "state -> foothold round trip at about half the latency of 'single') or 'single' "
    "(SingleThreadedExecutor, rclpy's default)")


def make_executor(node: Any) -> Any:
    """The executor that spins ``node``: its ``executor`` parameter when it declares one
    (:data:`EXECUTOR_PARAM`), else rclpy's SingleThreadedExecutor. StartupError for an unknown name.

    The EventsExecutor of the PyPI wheels (rclpy 7.1.5) busy-waits in ``spin()`` (a full core with
    nothing to do); :func:`spin_executor` therefore spins it with ``spin_once(timeout)``, which sleeps."""
    from rclpy.executors import SingleThreadedExecutor

    name = node.get_parameter("executor").value if node.has_parameter("executor") else "single"
    if name not in EXECUTORS:
        raise StartupError(f"parameter 'executor' must be one of {', '.join(EXECUTORS)}, got {name!r}")
    if name == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            node.get_logger().warning("this rclpy has no EventsExecutor: using SingleThreadedExecutor")
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


def wall_timer(node: Any, period_s: float, callback: Callable[[], Any]) -> Any:
    """A timer on the steady (wall) clock: it keeps running with ``use_sim_time`` when no /clock
    comes (ROS-time timers then never fire), for watchdogs, discovery and housekeeping."""
    from rclpy.clock import Clock, ClockType
    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


MAX_PARAM_FILE_BYTES = 16 * 1024 * 1024  # no parameter file a node reads is larger


def input_file(param: str, value: str, max_bytes: int = MAX_PARAM_FILE_BYTES) -> Path:
    """``value`` of path parameter ``param`` as a file to read: it must be a regular file of at most
    ``max_bytes`` (a FIFO, a device such as /dev/zero or a directory would hang or fail the read)."""
    import stat

    path = _path(param, value)
    try:
        st = path.stat()
    except OSError as exc:
        raise StartupError(f"parameter {param!r}: cannot read {value!r}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise StartupError(f"parameter {param!r}: {value!r} is not a regular file")
    if st.st_size > max_bytes:
        raise StartupError(f"parameter {param!r}: {value!r} is {st.st_size} bytes (limit {max_bytes})")
    return path


def output_file(param: str, value: str) -> Path:
    """``value`` of path parameter ``param`` as a file to write at exit: checked now, at start-up
    (its directory exists and is writable, and it is not a directory or a special file)."""
    import os
    import stat

    path = _path(param, value)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise StartupError(f"parameter {param!r}: directory {str(parent)!r} of {value!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise StartupError(f"parameter {param!r}: directory {str(parent)!r} is not writable")
    try:
        st = path.stat()
    except OSError:
        return path
    if not stat.S_ISREG(st.st_mode):
        raise StartupError(f"parameter {param!r}: {value!r} exists and is not a regular file")
    return path


def _path(param: str, value: str) -> Path:
    if not value.strip() or "\x00" in value or len(value) > 4096:
        raise StartupError(f"parameter {param!r}: {value!r} is not a usable path")
    return Path(value)  # as given: ROS does not expand '~' either


class Window:
    """The last ``capacity`` samples of a figure (latencies), in one preallocated array.

    A node keeps it for its whole run: its memory is fixed at construction (a deque of Python
    floats grows by 32 bytes a sample until full), so resident memory stays flat under load.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"window capacity must be >= 1, got {capacity}")
        self._values = np.zeros(int(capacity))
        self._count = 0

    def append(self, value: float) -> None:
        self._values[self._count % self._values.size] = value
        self._count += 1

    def __len__(self) -> int:
        return min(self._count, self._values.size)

    def values(self) -> np.ndarray:
        """A copy of the samples held (in no particular order)."""
        return self._values[:len(self)].copy()

    def percentiles(self, *qs: float) -> list[float]:
        """The given percentiles of the samples held (NaN when empty)."""
        v = self._values[:len(self)]
        return [float(np.percentile(v, q)) if v.size else float("nan") for q in qs]


def run_node(spec: NodeSpec, argv: Sequence[str] | None = None, early_signals: list[int] | None = None) -> int:
    """The ``main()`` of a node: --help, params-file checks, rclpy.init, spin, clean shutdown.

    The node may define ``finished`` (an rclpy Future; spinning stops when it is done),
    ``exit_code`` (int), ``foreground()`` (run in the main thread while a background thread
    spins, e.g. the teleop keyboard loop) and ``close()`` (always called before shutdown, also
    after SIGINT/SIGTERM: the recorder finishes its bag there). ``early_signals``: the list a console
    script of :mod:`elm_footstep.nodes.entry` collects SIGINT / SIGTERM in from its first line on; a
    graceful node stops at once for any signal in it.
    """
    as_program = argv is None  # a console script / ``python -m``, not a call from other code
    argv = list(sys.argv if argv is None else argv)
    user_args, ros_args = split_args(argv)
    if "-h" in user_args or "--help" in user_args:
        sys.stdout.write(help_text(spec))
        return EXIT_OK
    if user_args:
        sys.stderr.write(f"{spec.executable}: unexpected arguments {user_args}; set parameters with "
                         f"--ros-args -p NAME:=VALUE (see --help)\n")
        return EXIT_STARTUP
    try:
        check_params_files(spec, ros_args)
    except StartupError as exc:
        sys.stderr.write(f"{spec.executable}: {exc}\n")
        return EXIT_STARTUP

    import signal
    import threading

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # A graceful node takes SIGINT/SIGTERM from here on, also while it is being built: a signal that
    # arrives then (the recorder has just created its bag) stops it as soon as it exists.
    early: list[int] = early_signals if early_signals is not None else []
    if spec.graceful_stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda signum, frame: early.append(signum))
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO if spec.graceful_stop else None)
    except Exception as exc:  # noqa: BLE001 - rcl reports bad --ros-args as RCLError
        sys.stderr.write(f"{spec.executable}: the ROS arguments were rejected: {exc}\n")
        return EXIT_STARTUP
    node = None
    executor = None
    spinner = None
    code = EXIT_OK
    startup_failed = False
    try:
        try:
            node = build_node(spec)
            executor = make_executor(node)
        except StartupError as exc:
            sys.stderr.write(f"{spec.executable}: {exc}\n")
            startup_failed = True
            return EXIT_STARTUP
        executor.add_node(node)
        # Everything built so far (rclpy, numpy, the model, the message classes: ~10^5 objects) lives as
        # long as the node: out of the collector's way, so that a full collection no longer walks it.
        # Such a collection paused the policy node for tens of ms at 400 Hz, long enough to overflow its
        # state queue (bench latency: the same 5-14 consecutive states lost in every run).
        gc.collect()
        gc.freeze()
        finished = getattr(node, "finished", None)
        foreground = getattr(node, "foreground", None)
        try:
            if foreground is not None:
                spinner = threading.Thread(target=_spin_quietly, args=(executor,), daemon=True)
                spinner.start()
                foreground()
            elif finished is not None:
                if spec.graceful_stop:
                    def stop(signum: int, frame: Any) -> None:
                        if not finished.done():
                            finished.set_result(signum)
                    signal.signal(signal.SIGINT, stop)
                    signal.signal(signal.SIGTERM, stop)
                    if early:
                        stop(early[0], None)
                # A timeout, so that a Python signal handler runs even when the graph is quiet.
                while rclpy.ok() and not finished.done():
                    executor.spin_once(timeout_sec=0.1)
            else:
                spin_executor(executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except StartupError as exc:
            sys.stderr.write(f"{spec.executable}: {exc}\n")
            code = EXIT_STARTUP
        code = code or int(getattr(node, "exit_code", EXIT_OK) or EXIT_OK)
        return code
    finally:
        try:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        finally:
            # Stop the spinning thread before the node goes away (else rcl aborts the process).
            if executor is not None:
                executor.shutdown(timeout_sec=2.0)
            if spinner is not None:
                spinner.join(timeout=2.0)
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
            if startup_failed and as_program:
                # The node failed while being built: nothing to save, and the half-built rclpy node cannot
                # be destroyed explicitly; its teardown at interpreter exit hung once in CI (a replay node
                # with a missing bag, 6 nodes starting on 2 cores). A program leaves at once, message out.
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(EXIT_STARTUP)


def spin_executor(executor: Any) -> None:
    """``executor.spin()``, except for the EventsExecutor (see :func:`make_executor`): it spins in
    periods of 0.1 s (``spin_until_future_complete`` on a future that never completes, which sleeps
    while idle and, unlike ``spin_once``, does not return to Python after every callback: at 2,000
    callbacks a second that loop cost the policy node a few µs a state)."""
    from rclpy.executors import Executor
    from rclpy.task import Future
    if isinstance(executor, Executor):
        executor.spin()
        return
    never = Future()
    while executor.context.ok():
        executor.spin_until_future_complete(never, timeout_sec=0.1)


def _spin_quietly(executor: Any) -> None:
    from rclpy.executors import ExternalShutdownException
    try:
        spin_executor(executor)
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
